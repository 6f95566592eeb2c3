#!/bin/sh
# Installs this brule bundle on the robot (run as root from the unpacked bundle directory):
#   /opt/brule/<bundle>/         this directory, copied
#   /opt/brule/current           symlink to it (the unit runs /opt/brule/current/brule)
#   /usr/local/bin/brule         symlink to the wrapper
#   /etc/systemd/system/brule.service, and /etc/default/brule if there is none yet
# An update is the same command from the newer bundle: `current` moves, the old version stays
# in /opt/brule/ for going back (`ln -sfn /opt/brule/<old> /opt/brule/current`), and
# /etc/default/brule is kept. It does not start or restart the service.
set -eu
src=$(cd "$(dirname "$0")" && pwd)
name=$(basename "$src")
dest=/opt/brule/$name
mkdir -p /opt/brule
if [ "$src" != "$dest" ]; then
  rm -rf "$dest.new"
  cp -a "$src" "$dest.new"
  rm -rf "$dest"
  mv "$dest.new" "$dest"
fi
ln -sfn "$dest" /opt/brule/current
ln -sfn /opt/brule/current/brule /usr/local/bin/brule
install -m 644 "$dest/systemd/brule.service" /etc/systemd/system/brule.service
if [ ! -e /etc/default/brule ]; then
  cat >/etc/default/brule <<'CONF'
# Read by brule.service. The launch config `brule run` starts with:
BRULE_CONFIG=/opt/brule/current/launch-configs/spot-ros2.yaml
# Extra `brule run` options, e.g. --planner brule-e
BRULE_ARGS=
# ROS 2 wire format of the peers: jazzy (Iron and newer) or humble (Foxy/Galactic/Humble).
# Default: the launch config's ros.distro, else ROS_DISTRO, else jazzy.
#BRULE_VARIANT=humble
#ROS_DOMAIN_ID=0
CONF
fi
systemctl daemon-reload 2>/dev/null || true
echo "installed $dest (now /opt/brule/current); start with: systemctl enable --now brule"
