#!/bin/bash
# Run a tier of `brule experiment run` as a Slurm job array (tested on a real single-node
# Slurm by experiments/slurm-local-test.sh).
#
# Each array task runs one deterministic shard (--shard I/N) of the (environment, trial) units
# and writes OUT/results-shard-I-of-N.csv; every task shares OUT/run.json (written atomically;
# a task refuses to run if an existing one differs). A task that is killed, cancelled or
# requeued resumes where it stopped when it runs again: finished rows are kept and skipped,
# and the rows it adds are bit for bit those of an uninterrupted run. Afterwards, join and plot
# (merge fails, naming the missing units, until every shard is complete):
#
#   brule experiment merge "$OUT" --out "$OUT/merged"
#   brule experiment report --in "$OUT/merged/results.csv" --out "$OUT/report"
#
# Usage:
#   brule experiment generate --seed 0 --out "$ENVS"        # once, on a login node
#   mkdir -p "$OUT/logs"
#   ENVS=/path/envs OUT=/path/out N=100 sbatch --array=0-99 \
#       --output="$OUT/logs/slurm-%A_%a.out" launch-configs/slurm-experiment.sh
#   # one shard again (after a cancel or a failure), same N, PARTIAL=1:
#   ENVS=... OUT=... N=100 PARTIAL=1 sbatch --array=37 --output=... launch-configs/slurm-experiment.sh
#
# Environment variables (sbatch passes the submitting shell's environment to the task):
#   ENVS     directory written by `brule experiment generate` (required)
#   OUT      output directory, shared by every task (required)
#   N        number of shards; the --array indices must be 0..N-1 (required). A task whose
#            array does not cover 0..N-1 exactly refuses to start unless PARTIAL=1 (for
#            resubmitting some shards of an existing run).
#   TIER     smoke | reduced | paper (default paper)
#   BRULE    path of the brule binary (default: `brule` on the task's PATH; a clear error if
#            neither is executable)
#   EXTRA    further `brule experiment run` arguments, e.g. "--trials 20" (default none);
#            every shard must get the same ones (run.json is checked)
#
# Resources: one CPU per task by default (fits any node; the work is split across tasks).
# Give a task more cores with `sbatch --cpus-per-task=C`: it runs C worker threads
# (SLURM_CPUS_PER_TASK). Memory: the paper tier needs well under 1 GB per task.
# Logs: Slurm's own file goes where --output says (the usage above puts it under OUT; the
# default below is the submit directory, appended to, never overwritten, on requeue); the
# task's output goes to OUT/logs/task-I-of-N.job-J.attempt-R.log, a new file per job and
# per requeue (R = SLURM_RESTART_COUNT).
#
# The environments directory and OUT must be on a file system every node sees.
#SBATCH --job-name=brule-experiment
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=24:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=brule-experiment-%A_%a.out

set -euo pipefail
fail() {
    echo "slurm-experiment.sh: $*" >&2
    exit 2
}
[ -n "${ENVS:-}" ] || fail "set ENVS to the directory written by brule experiment generate"
[ -n "${OUT:-}" ] || fail "set OUT to the shared output directory"
[ -n "${N:-}" ] || fail "set N to the number of shards (the --array size)"
[[ "$N" =~ ^[1-9][0-9]*$ ]] || fail "N must be a positive integer, got '$N'"
[ -n "${SLURM_ARRAY_TASK_ID:-}" ] || fail "submit as an array: sbatch --array=0-$((N - 1)) ..."
I="$SLURM_ARRAY_TASK_ID"
((I < N)) || fail "array task $I is not a shard of N=$N (use --array=0-$((N - 1)))"
if [ "${PARTIAL:-0}" != 1 ]; then
    count="${SLURM_ARRAY_TASK_COUNT:-}"
    lo="${SLURM_ARRAY_TASK_MIN:-}"
    hi="${SLURM_ARRAY_TASK_MAX:-}"
    if [ "$count" != "$N" ] || [ "$lo" != 0 ] || [ "$hi" != $((N - 1)) ]; then
        fail "the array (${count:-?} tasks, ${lo:-?}..${hi:-?}) does not cover the N=$N shards 0..$((N - 1)); submit --array=0-$((N - 1)), or set PARTIAL=1 to resubmit some shards"
    fi
fi
TIER="${TIER:-paper}"
if [ -n "${BRULE:-}" ]; then
    [ -x "$BRULE" ] || fail "BRULE=$BRULE is not an executable file"
else
    BRULE="$(command -v brule || true)"
    [ -n "$BRULE" ] || fail "brule is not on the task's PATH ($PATH); set BRULE=/path/to/brule"
fi
[ -f "$ENVS/manifest.yaml" ] || fail "$ENVS/manifest.yaml not found (run brule experiment generate)"

mkdir -p "$OUT/logs"
log="$OUT/logs/task-$I-of-$N.job-${SLURM_ARRAY_JOB_ID:-${SLURM_JOB_ID:-0}}.attempt-${SLURM_RESTART_COUNT:-0}.log"
echo "task $I of $N on $(hostname), log $log" >&2
# shellcheck disable=SC2086  # EXTRA is a list of arguments
exec "$BRULE" experiment run \
    --tier "$TIER" \
    --envs "$ENVS" \
    --out "$OUT" \
    --shard "$I/$N" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --quiet ${EXTRA:-} >"$log" 2>&1
