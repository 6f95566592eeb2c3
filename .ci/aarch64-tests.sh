#!/usr/bin/env bash
# Runs the test suite's aarch64 binaries under qemu-aarch64; runs inside the sid build chroot
# (called by .ci/aarch64, inside a private network namespace).
#   aarch64-tests.sh LIST SKIP_FILE OUT_DIR
# LIST: lines `SOURCE EXECUTABLE` (from `cargo test --no-run`). SKIP_FILE: lines
# `SOURCE FILTER REASON...`: FILTER `*` skips the whole binary, otherwise it is passed to the
# binary as `--skip FILTER` (libtest: every test whose name contains it). Writes a log per
# binary to OUT_DIR and OUT_DIR/summary (`passed N`, `failed N`, `not-run N`, failed names).
set -uo pipefail
list=$1 skipfile=$2 out=$3
# A test that cannot run here (no private network namespace, no Python peer) fails under CI
# instead of printing SKIPPED and passing (brule::ros::peers::skip_test): a pass is a real one.
# Those that cannot run under qemu are in SKIP_FILE, with the reason.
export CI=true
# Tests of two real-time processes over DDS (tests/hil.rs) scale their wall-clock deadlines by
# this: under qemu-user both processes are emulated, and odometry arrived 0.5-1.1 s old at the
# robot side where the robot's config allows 0.5 s (measured on the 2-core VM, idle).
export BRULE_TEST_SLOWDOWN=${BRULE_TEST_SLOWDOWN:-4}
mkdir -p "$out"
passed=0 failed=0 notrun=0
: >"$out/failures"
: >"$out/not-run"
# Per-binary wall limit: a hang is a failure, not a stuck CI job.
LIMIT_S=${BRULE_AARCH64_TEST_LIMIT_S:-2400}
while read -r src exe; do
  [[ -n "$src" ]] || continue
  key=$(echo "$src" | tr '/.' '__')
  whole=""
  skips=()
  while read -r s_src s_filter s_reason; do
    [[ "$s_src" == "$src" ]] || continue
    if [[ "$s_filter" == "*" ]]; then whole=$s_reason; else skips+=(--skip "$s_filter"); fi
  done < <(grep -v '^[[:space:]]*\(#\|$\)' "$skipfile")
  if [[ -n "$whole" ]]; then
    n=$(qemu-aarch64 "$exe" --list 2>/dev/null | grep -c ': test$' || true)
    notrun=$((notrun + n))
    echo "$src: all $n tests not run: $whole" >>"$out/not-run"
    continue
  fi
  if ((${#skips[@]})); then
    n_all=$(qemu-aarch64 "$exe" --list 2>/dev/null | grep -c ': test$' || true)
    n_run=$(qemu-aarch64 "$exe" --list "${skips[@]}" 2>/dev/null | grep -c ': test$' || true)
    notrun=$((notrun + n_all - n_run))
    echo "$src: $((n_all - n_run)) tests not run (${skips[*]})" >>"$out/not-run"
  fi
  start=$(date +%s)
  timeout "$LIMIT_S" qemu-aarch64 "$exe" "${skips[@]}" >"$out/$key.log" 2>&1
  rc=$?
  secs=$(($(date +%s) - start))
  res=$(grep '^test result:' "$out/$key.log" | tail -1)
  p=$(echo "$res" | sed -n 's/.* \([0-9]*\) passed.*/\1/p')
  f=$(echo "$res" | sed -n 's/.* \([0-9]*\) failed.*/\1/p')
  p=${p:-0} f=${f:-0}
  if [[ $rc -ne 0 && $f -eq 0 ]]; then
    # Crashed, timed out or the harness failed: count the binary as one failure.
    f=1
    echo "$src: exit status $rc without a failed test (crash or timeout after ${secs} s); see $key.log" >>"$out/failures"
  fi
  grep '^test .* FAILED$' "$out/$key.log" | sed "s|^|$src: |" >>"$out/failures" || true
  # Parts a test left out itself (it passed without them): listed with the tests not run.
  grep '^SKIPPED' "$out/$key.log" | sed "s|^|$src: (inside a passing test) |" >>"$out/not-run" || true
  passed=$((passed + p)) failed=$((failed + f))
  echo "$src: $p passed, $f failed, ${secs} s" >&2
done <"$list"
{
  echo "passed $passed"
  echo "failed $failed"
  echo "not-run $notrun"
} >"$out/summary"
