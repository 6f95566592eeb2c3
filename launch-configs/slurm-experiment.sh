#!/bin/bash
# Run the paper tier of `brule experiment run` as a Slurm job array.
#
# Each array task runs one deterministic shard (--shard I/N) of the (environment, trial) units
# and writes OUT/results-shard-I-of-N.csv; every task writes the same OUT/run.json (a task
# refuses to run if an existing one differs). A task that is killed or preempted resumes where
# it stopped when resubmitted: finished rows are skipped. Afterwards, join and plot:
#
#   brule experiment merge "$OUT" --out "$OUT/merged"
#   brule experiment report --in "$OUT/merged/results.csv" --out "$OUT/report"
#
# Usage (N = number of array tasks; keep it equal to the --array size):
#   brule experiment generate --seed 0 --out "$ENVS"        # once, on a login node
#   ENVS=/path/envs OUT=/path/out N=100 sbatch --array=0-99 launch-configs/slurm-experiment.sh
#
# The environments directory and OUT must be on a file system every node sees.
#SBATCH --job-name=brule-experiment
#SBATCH --cpus-per-task=4
#SBATCH --mem=4G
#SBATCH --time=24:00:00
#SBATCH --requeue
#SBATCH --output=brule-experiment-%A_%a.log

set -euo pipefail
: "${ENVS:?set ENVS to the directory written by brule experiment generate}"
: "${OUT:?set OUT to the shared output directory}"
: "${N:?set N to the number of array tasks}"
: "${SLURM_ARRAY_TASK_ID:?submit with sbatch --array=0-$((N - 1))}"
BRULE="${BRULE:-brule}"
TIER="${TIER:-paper}"

mkdir -p "$OUT"
exec "$BRULE" experiment run \
    --tier "$TIER" \
    --envs "$ENVS" \
    --out "$OUT" \
    --shard "${SLURM_ARRAY_TASK_ID}/${N}" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --quiet
