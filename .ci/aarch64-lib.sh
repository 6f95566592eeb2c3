# Shared by .ci/aarch64 and .ci/aarch64-toolchain (sourced, not run): paths under
# target/aarch64/ and the helpers that enter the two root file systems.
#   target/aarch64/sid/        Debian sid x86_64 chroot: the cross toolchain (build, tests, bundle)
#   target/aarch64/bullseye/   Debian bullseye arm64 root file system (glibc 2.31): bundle check
#   target/aarch64/tools/      debootstrap and qemu-user-static, unpacked from bookworm's .debs
# Only /proc is ever mounted into either tree, and it is unmounted on exit, so deleting
# target/ can never reach into the host through a mount.
A="$PWD/target/aarch64"
SID="$A/sid"
ROOTFS="$A/bullseye"
TOOLS="$A/tools"
TRIPLE=aarch64-unknown-linux-gnu
MIRROR="${BRULE_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
export DEBOOTSTRAP_DIR="$TOOLS/root/usr/share/debootstrap"
DEBOOTSTRAP="$TOOLS/root/usr/sbin/debootstrap"
QEMU_STATIC="$TOOLS/root/usr/bin/qemu-aarch64-static"
mkdir -p "$A" "$TOOLS"

log() { echo "[aarch64 $(date -u +%H:%M:%S)] $*" >&2; }
stamp() { [[ -e "$A/.stamp-$1" ]]; }
done_stamp() { touch "$A/.stamp-$1"; }

MOUNTED=()
# mount_proc DIR: mounts /proc at DIR/proc (once) and remembers it for unmount_all.
mount_proc() {
  if ! mountpoint -q "$1/proc"; then
    mkdir -p "$1/proc"
    mount -t proc proc "$1/proc"
    MOUNTED+=("$1/proc")
  fi
}
unmount_all() {
  local m
  for m in "${MOUNTED[@]}"; do
    mountpoint -q "$m" && { umount "$m" 2>/dev/null || umount -l "$m"; }
  done
  MOUNTED=()
}
trap unmount_all EXIT
# safe_rm DIR: deletes a tree that may hold a chroot, refusing while anything is mounted in it.
safe_rm() {
  [[ -e "$1" ]] || return 0
  if grep -q " $(realpath "$1")/" /proc/mounts; then
    echo "refusing to delete $1: something is mounted inside it (see /proc/mounts)" >&2
    return 1
  fi
  rm -rf --one-file-system "$1"
}

# in_sid 'command line': runs it in the sid chroot with a clean environment (extra variables
# in the SID_ENV array). in_sid_netns: the same inside a fresh network namespace with only `lo`
# up, so that DDS discovery traffic cannot leave the machine; `lo` gets the MULTICAST flag, as
# in .ci/test (RustDDS announces itself by multicast; see src/ros/discovery.rs).
SID_ENV=()
sid_cmd() {
  SID_CMD=(chroot "$SID" /usr/bin/env -i HOME=/root TERM=dumb LANG=C.UTF-8
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
    DEBIAN_FRONTEND=noninteractive CARGO_TERM_COLOR=never "${SID_ENV[@]}" bash -c "$1")
}
in_sid() {
  mount_proc "$SID"
  sid_cmd "$1"
  "${SID_CMD[@]}"
}
in_sid_netns() {
  mount_proc "$SID"
  sid_cmd "$1"
  unshare -n bash -c 'ip link set lo up && ip link set lo multicast on && exec "$@"' netns "${SID_CMD[@]}"
}
