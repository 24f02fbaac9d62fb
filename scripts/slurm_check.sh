#!/usr/bin/env bash
# A real Slurm check of the batch layer: a one-node cluster on this machine runs the docs'
# job-array recipe (scripts/gait_array.sbatch) with 2 tasks on one output folder and a small
# gait problem, cancels one task in the middle of a start, and checks that the other task
# takes that start over and finishes every start exactly once, and that --report-only
# counts them all.
#
#   scripts/slurm_check.sh [GAIT_BINARY]     (default: target/release/gait)
#
# Installs slurm-wlm and munge with apt-get if they are missing (as root); skips with a
# message, exit 0, only where apt-get cannot reach its package registry. Starts munged,
# slurmctld and slurmd, and stops the daemons it started on exit.
set -euo pipefail
cd "$(dirname "$0")/.."
GAIT=$(realpath "${1:-target/release/gait}")
[ -x "$GAIT" ] || { echo "slurm_check: no gait binary at $GAIT (build it first)" >&2; exit 1; }
say() { echo "slurm_check: $*"; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    say "installing slurm-wlm and munge"
    if ! apt-get update -q >/tmp/slurm_check_apt.log 2>&1; then
        say "SKIP: apt-get cannot reach its package registry (see /tmp/slurm_check_apt.log)"
        exit 0
    fi
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >>/tmp/slurm_check_apt.log 2>&1 \
        || { tail -20 /tmp/slurm_check_apt.log; say "apt-get install failed"; exit 1; }
fi

WORK=$(mktemp -d /tmp/slurm_check.XXXXXX)
chmod 755 "$WORK"
HOST=$(hostname)
export SLURM_CONF=$WORK/slurm.conf
STARTED=()
PASSED=
cleanup() { # stop the daemons this script started; keep the folder (logs) unless it passed
    local pidfile pid
    for pidfile in "${STARTED[@]}"; do
        pid=$(cat "$pidfile" 2>/dev/null) || continue
        kill "$pid" 2>/dev/null || true
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    done
    if [ -n "$PASSED" ]; then rm -rf "$WORK"; else echo "slurm_check: logs kept in $WORK"; fi
}
trap cleanup EXIT

mkdir -p "$WORK/ctld" "$WORK/d" "$WORK/munge"
chown munge:munge "$WORK/munge"
cat >"$SLURM_CONF" <<EOF
ClusterName=check
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/builtin
MpiDefault=none
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
StateSaveLocation=$WORK/ctld
SlurmdSpoolDir=$WORK/d
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/slurmctld.log
SlurmdLogFile=$WORK/slurmd.log
NodeName=$HOST CPUs=$(nproc) State=UNKNOWN
PartitionName=check Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF

# munge: the package's key; a daemon of our own unless one already answers
if ! munge -n </dev/null >/dev/null 2>&1; then
    [ -f /etc/munge/munge.key ] || mungekey --create >/dev/null
    mkdir -p /run/munge && chown munge:munge /run/munge
    runuser -u munge -- munged --pid-file="$WORK/munge/munged.pid" 2>"$WORK/munged.log" \
        || munged --force --pid-file="$WORK/munge/munged.pid" 2>>"$WORK/munged.log"
    STARTED+=("$WORK/munge/munged.pid")
fi
slurmctld -f "$SLURM_CONF"
STARTED+=("$WORK/slurmctld.pid")
slurmd -f "$SLURM_CONF"
STARTED+=("$WORK/slurmd.pid")
for _ in $(seq 60); do
    sinfo -h -o %T 2>/dev/null | grep -q -E '^idle' && break
    sleep 1
done
sinfo -h -o %T | grep -q -E '^idle' || { tail -20 "$WORK"/slurm*.log; say "the node never became idle"; exit 1; }
say "one-node cluster up: $(sinfo -h -o '%P %D %c %T')"

# the docs' recipe, 2 tasks of 1 CPU, on a small problem: 4 starts of a few seconds each
OUT=$WORK/out
cat >"$WORK/small.toml" <<EOF
objectives = ["effort"]
[problem]
nodes = 8
max_iter_per_stage = 25
max_time_per_stage_s = 0.0
restore_at_start = false
EOF
STARTS=4
JOB=$(sbatch --parsable --array=1-2 --cpus-per-task=1 --time=00:20:00 --output="$WORK/task_%a.log" \
    --chdir="$PWD" \
    --export=ALL,GAIT="$GAIT",OUTPUT="$OUT",STARTS=$STARTS,GAIT_ARGS="--config $WORK/small.toml",STUDIES_CLAIM_TIMEOUT_S=5 \
    scripts/gait_array.sbatch)
say "submitted job array $JOB (2 tasks)"

# cancel task 1 while it holds a claim of an unfinished start
claim_of_task() { # the claim file held by the gait process of array task $1, if any
    local pid
    for pid in $(pgrep -x "$(basename "$GAIT" | cut -c1-15)"); do
        if tr '\0' '\n' <"/proc/$pid/environ" 2>/dev/null | grep -qx "SLURM_ARRAY_JOB_ID=$JOB" \
            && tr '\0' '\n' <"/proc/$pid/environ" 2>/dev/null | grep -qx "SLURM_ARRAY_TASK_ID=$1"; then
            grep -l "\"owner\":\"$HOST:$pid\"" "$OUT"/starts/*.claim 2>/dev/null | head -1 || true
            return 0
        fi
    done
}
CLAIM=
for _ in $(seq 600); do
    CLAIM=$(claim_of_task 1)
    [ -n "$CLAIM" ] && break
    sleep 0.1
done
[ -n "$CLAIM" ] || { cat "$WORK"/task_*.log; say "task 1 never held a claim"; exit 1; }
ID=$(basename "$CLAIM" .claim)
scancel "${JOB}_1"
say "cancelled task 1 while it held $ID"
sleep 1
[ -f "$CLAIM" ] || { say "the cancelled task's claim is gone"; exit 1; }
[ ! -f "$OUT/starts/$ID.json" ] || { say "$ID was finished before the cancel"; exit 1; }

for _ in $(seq 600); do
    [ -z "$(squeue -h -j "$JOB" 2>/dev/null)" ] && break
    sleep 1
done
[ -z "$(squeue -h -j "$JOB")" ] || { say "the job array did not end in 10 minutes"; exit 1; }
say "task 2's log:"
sed 's/^/    /' "$WORK/task_2.log"

solved() { grep -h -o -E '^\[[0-9]+/[0-9]+\] [a-z_0-9]+: (success|no success) in' "$@" 2>/dev/null \
    | sed -E 's/^\[[0-9]+\/[0-9]+\] ([a-z_0-9]+):.*/\1/' || true; }
grep -q "$ID: taking over from $HOST:" "$WORK/task_2.log" || { say "task 2 did not take $ID over"; exit 1; }
EACH=$(solved "$WORK/task_1.log" "$WORK/task_2.log" | sort | uniq -c | awk '{print $1}' | sort -u | tr '\n' ' ')
COUNT=$(solved "$WORK/task_1.log" "$WORK/task_2.log" | sort -u | wc -l)
[ "$COUNT" = "$STARTS" ] && [ "$EACH" = "1 " ] \
    || { say "expected each of $STARTS starts solved once, got $COUNT starts, counts '$EACH'"; exit 1; }
for s in $(seq $STARTS); do
    f=$OUT/starts/effort_seed$(printf %03d "$s")
    [ -f "$f.json" ] && [ ! -e "$f.claim" ] || { say "$f: no record, or a claim left"; exit 1; }
done
"$GAIT" --config "$WORK/small.toml" --starts $STARTS --output "$OUT" --report-only >"$WORK/report.txt" 2>&1 || true
COUNTED=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['objectives']['effort']['starts_on_disk'])" \
    "$OUT/summary.json")
[ "$COUNTED" = "$STARTS" ] || { say "--report-only counted $COUNTED starts, not $STARTS"; exit 1; }
say "passed: task 2 took $ID over from the cancelled task 1; $STARTS starts, each solved once; --report-only counts $COUNTED"
PASSED=1
