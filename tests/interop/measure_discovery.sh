#!/usr/bin/env bash
# Repeats the start-up measurements behind the table in src/ros/discovery.rs: time from creating
# our node to its first odometry from an already running Fast DDS peer
# (tests/fastdds_interop.rs) and Cyclone DDS peer (tests/ros_interop.rs), each in a fresh private
# network namespace, with `lo` as it comes (no MULTICAST flag) and with `lo multicast on`.
# Needs root (unshare -n), the built test binaries, $BRULE_FASTDDS_PEER (or a built peer) and
# $BRULE_CYCLONEDDS_PYTHON (or target/pyvenv). Prints one `DISCOVERY ...` line per run.
# Usage: tests/interop/measure_discovery.sh LABEL REPEATS FASTDDS_INTEROP_BIN ROS_INTEROP_BIN
#   (the binaries: `cargo test --test fastdds_interop --test ros_interop --no-run` prints them)
set -euo pipefail
label=$1 n=$2 fastdds_bin=$3 ros_bin=$4
for flag in off on; do
  mc=""
  [[ $flag == on ]] && mc="ip link set lo multicast on &&"
  for _ in $(seq 1 "$n"); do
    for t in "$fastdds_bin a_running_fastdds_peer_is_discovered_within_2_s" \
             "$ros_bin a_running_cyclone_peer_start_up_time_is_measured"; do
      read -r bin name <<<"$t"
      unshare -n bash -c "ip link set lo up && $mc $bin --exact $name --nocapture 2>&1" \
        | { grep -oE "DISCOVERY.*|panicked.*" || echo "DISCOVERY $name: no result"; } | sed "s/^/$label /"
    done
  done
done
