#!/bin/bash
# End-to-end test of launch-configs/slurm-experiment.sh on a real, local, single-node Slurm.
#
# Starts munged, slurmctld and slurmd (Debian's slurm-wlm 22.05 + munge) on localhost only,
# with every file (config, key, sockets, state, logs) in a temporary directory; nothing in
# /etc is changed and no port is opened beyond localhost's slurmctld/slurmd ports (6817,
# 6818, bound on 127.0.0.1's node). Then:
#   1. runs the smoke tier unsharded (the reference);
#   2. checks that an array smaller than N is refused (N=4, --array=0-1);
#   3. submits the smoke tier as an array of 4 shards, cancels shard 1 while it runs, checks
#      that `merge` fails naming the missing units, resubmits shard 1 (PARTIAL=1), which
#      resumes;
#   4. merges and compares with the unsharded run: equal in every column but the wall time.
# Prints the runtime. Exit 0 on success.
#
# Usage (as root; needs `apt-get install slurm-wlm munge`):
#   BRULE=target/release/brule experiments/slurm-local-test.sh
# BRULE defaults to target/release/brule, then target/debug/brule.
set -euo pipefail
t_start=$(date +%s)
here="$(cd "$(dirname "$0")/.." && pwd)"
script="$here/launch-configs/slurm-experiment.sh"
die() {
    echo "slurm-local-test: FAIL: $*" >&2
    exit 1
}
[ "$(id -u)" = 0 ] || die "run as root (slurmd must start jobs as the submitting user)"
for tool in munged slurmctld slurmd sbatch squeue scancel sinfo; do
    command -v "$tool" >/dev/null || die "$tool not found: apt-get install slurm-wlm munge"
done
if [ -z "${BRULE:-}" ]; then
    for b in "$here/target/release/brule" "$here/target/debug/brule"; do
        [ -x "$b" ] && BRULE="$b" && break
    done
fi
[ -x "${BRULE:-}" ] || die "no brule binary: build it or set BRULE"
BRULE="$(cd "$(dirname "$BRULE")" && pwd)/$(basename "$BRULE")"

W="$(mktemp -d /tmp/brule-slurm-test.XXXXXX)"
chmod 755 "$W"
mkdir -p "$W/state" "$W/spool" "$W/log"
echo "work directory $W, brule $BRULE"

# --- munge with a private key and socket
dd if=/dev/urandom of="$W/munge.key" bs=1024 count=1 status=none
chmod 600 "$W/munge.key"
munged --force --key-file="$W/munge.key" --socket="$W/munge.sock" \
    --pid-file="$W/munged.pid" --log-file="$W/log/munged.log" --seed-file="$W/munge.seed"

cleanup() {
    set +e
    [ -n "${SLURM_CONF:-}" ] && scancel --quiet --user=root >/dev/null 2>&1
    for p in slurmd slurmctld munged; do
        [ -f "$W/$p.pid" ] && kill "$(cat "$W/$p.pid")" 2>/dev/null
    done
    sleep 1
    if [ "${KEEP:-0}" = 1 ]; then echo "kept $W"; else rm -rf "$W"; fi
}
trap cleanup EXIT

cpus=$(nproc)
mem=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2))
cat >"$W/slurm.conf" <<EOF
ClusterName=brule-local
SlurmctldHost=localhost
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$W/munge.sock
StateSaveLocation=$W/state
SlurmdSpoolDir=$W/spool
SlurmctldPidFile=$W/slurmctld.pid
SlurmdPidFile=$W/slurmd.pid
SlurmctldLogFile=$W/log/slurmctld.log
SlurmdLogFile=$W/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$W/slurm.conf"
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 60); do
    state=$(sinfo -h -N -o %t 2>/dev/null | head -1 || true)
    [ "$state" = idle ] && break
    sleep 1
done
[ "$state" = idle ] || die "the node did not come up (state '$state'); see $W/log"
echo "slurm up: $(sinfo -h -o '%P %D %c %t')"

wait_job() { # wait until job $1 has left the queue
    while [ -n "$(squeue -h -j "$1" 2>/dev/null)" ]; do sleep 1; done
}
strip_time() { # the CSV without its plan_time_s column, sorted
    awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "plan_time_s") c = i }
             { $c = ""; print }' OFS=, "$1" | sort
}

# --- 1. the reference, unsharded
"$BRULE" experiment generate --seed 0 --out "$W/envs" >/dev/null
t0=$(date +%s)
"$BRULE" experiment run --tier smoke --envs "$W/envs" --out "$W/whole" --quiet --threads "$cpus"
t_whole=$(($(date +%s) - t0))
"$BRULE" experiment merge "$W/whole" --out "$W/whole-merged" >/dev/null

# --- 2. an array that does not cover N is refused
mkdir -p "$W/bad/logs"
job=$(ENVS="$W/envs" OUT="$W/bad" N=4 TIER=smoke BRULE="$BRULE" sbatch --parsable \
    --array=0-1 --output="$W/bad/logs/slurm-%A_%a.out" "$script")
wait_job "$job"
grep -q "does not cover the N=4 shards" "$W/bad/logs/slurm-${job}_0.out" ||
    die "N=4 with --array=0-1 was not refused: $(cat "$W/bad/logs/"*)"
[ ! -e "$W/bad/results-shard-0-of-4.csv" ] || die "the refused task wrote results"
echo "ok: N=4 with --array=0-1 refused"

# --- 3. the array, one shard cancelled mid-run and resubmitted
OUT="$W/sharded"
mkdir -p "$OUT/logs"
submit() { # $1 = array spec, $2 = PARTIAL
    ENVS="$W/envs" OUT="$OUT" N=4 TIER=smoke BRULE="$BRULE" PARTIAL="$2" sbatch --parsable \
        --array="$1" --output="$OUT/logs/slurm-%A_%a.out" "$script"
}
job=$(submit 0-3 0)
victim="$OUT/results-shard-1-of-4.csv"
for _ in $(seq 600); do # cancel shard 1 once it has written a row (mid-trial)
    [ -f "$victim" ] && [ "$(wc -l <"$victim")" -ge 3 ] && break
    sleep 0.2
done
scancel "${job}_1"
rows_at_cancel=$(($(wc -l <"$victim" 2>/dev/null || echo 1) - 1))
wait_job "$job"
echo "shard 1 cancelled with $rows_at_cancel rows"
if "$BRULE" experiment merge "$OUT" --out "$W/partial" 2>"$W/merge-error.txt"; then
    die "merge of an incomplete run succeeded"
fi
grep -q "incomplete run" "$W/merge-error.txt" || die "merge error: $(cat "$W/merge-error.txt")"
echo "ok: merge refused the incomplete run: $(head -c 300 "$W/merge-error.txt")"
job2=$(submit 1 1)
wait_job "$job2"
grep -h "skipped" "$OUT/logs/"task-1-of-4.job-"$job2"*.log || true

# --- 4. merged shards equal the unsharded run
"$BRULE" experiment merge "$OUT" --out "$W/sharded-merged"
if ! diff <(strip_time "$W/whole-merged/results.csv") <(strip_time "$W/sharded-merged/results.csv") \
    >"$W/diff.txt"; then
    head -20 "$W/diff.txt" >&2
    die "merged shards differ from the unsharded run"
fi
n=$(($(wc -l <"$W/sharded-merged/results.csv") - 1))
echo "ok: $n merged rows equal the unsharded run (wall times aside)"
echo "PASS in $(($(date +%s) - t_start)) s (unsharded smoke run $t_whole s)"
