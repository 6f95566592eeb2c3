#!/bin/sh
# Fuzz smoke: every target for a few seconds on a scratch copy of its committed corpus
# (fuzz/corpus/<target> is not modified). A crash exits non-zero and leaves the input in
# fuzz/artifacts/<target>/.
#
#   fuzz/smoke.sh [SECONDS_PER_TARGET]        (default 10; needs nightly and cargo-fuzz)
#
# Build flags: release with debug assertions (-O -a), no sanitizer: brule's unsafe code is
# the libapriltag binding and the C libraries (libapriltag, libopencv) come uninstrumented
# from Debian, so ASan would slow the runs without covering them. libFuzzer's own limits
# catch runaway allocation (-malloc_limit_mb) and hangs (-timeout).
set -eu
cd "$(dirname "$0")/.."
secs=${1:-10}
targets="map_yaml launch_config calib_ros calib_opencv rig run_log ros_msgs detector"
flags="-O -a --sanitizer none"
# shellcheck disable=SC2086
cargo +nightly fuzz build $flags
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
for t in $targets; do
    mkdir -p "$scratch/$t"
    if [ -d "fuzz/corpus/$t" ]; then
        cp -r "fuzz/corpus/$t/." "$scratch/$t/"
    fi
    echo "== $t (${secs}s)"
    # shellcheck disable=SC2086
    if ! cargo +nightly fuzz run $flags "$t" "$scratch/$t" -- \
        -max_total_time="$secs" -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=20 \
        -print_final_stats=1 >"$scratch/$t.log" 2>&1; then
        tail -40 "$scratch/$t.log" >&2
        echo "fuzz target $t failed: the input is in fuzz/artifacts/$t/" >&2
        exit 1
    fi
    grep -E "^stat::number_of_executed_units" "$scratch/$t.log" || true
done
