#!/usr/bin/env bash
# The Slurm path on a real single-node Slurm: installs slurm-wlm and munge from Debian's
# packages when missing, starts munged, slurmctld and slurmd with a private configuration
# under a temporary folder (nothing under /etc is changed), and then checks, with the
# scripts users copy (docs/slurm/):
#   1. a 1-based array (--array=1-3%2) plus its dependent merge: merged == unsharded (cmp);
#   2. an array with a failing task: the merge job is cancelled, and a manual `merge` refuses
#      and names the missing runs;
#   3. a running task requeued (scontrol requeue): it stops on SIGTERM keeping its finished
#      runs, resumes, and the final merge is still identical.
# Stops every daemon it started, by PID. Usage: tests/slurm/run.sh [path/to/rise-pso]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=$(realpath "${1:-$root/target/release/rise-pso}")
[ -x "$bin" ] || { echo "slurm test: no binary at $bin (build it first)" >&2; exit 1; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  echo "slurm test: installing slurm-wlm and munge"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    slurm-wlm munge >/dev/null
fi

t=$(mktemp -d /tmp/rise-pso-slurm.XXXXXX)
chmod 755 "$t"
pids=()
cleanup() {
  local rc=$?
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$p" 2>/dev/null || true
  done
  if [ $rc -ne 0 ]; then
    echo "slurm test: FAILED; logs:" >&2
    tail -n 20 "$t"/*.log >&2 2>/dev/null || true
  fi
  rm -rf "$t"
  exit $rc
}
trap cleanup EXIT

# munge: its own key, socket and files under $t.
mkdir -p "$t/munge" /run/munge
chown munge:munge "$t/munge" /run/munge
chmod 711 "$t/munge"
mungekey --create --keyfile="$t/munge/munge.key" --force
chown munge:munge "$t/munge/munge.key"
chmod 600 "$t/munge/munge.key"
sock=$t/munge/munge.socket
runuser -u munge -- munged --foreground --key-file="$t/munge/munge.key" --socket="$sock" \
  --pid-file="$t/munge/munged.pid" --log-file="$t/munge.log" --seed-file="$t/munge/seed" >"$t/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 50); do [ -S "$sock" ] && break; sleep 0.1; done
[ -S "$sock" ] || { echo "slurm test: munged did not start" >&2; exit 1; }

host=$(hostname -s)
# Two free TCP ports on the loopback for slurmctld and slurmd (no clash with another Slurm).
read -r ctld_port slurmd_port < <(python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s:
    x.bind(("127.0.0.1", 0))
print(*(x.getsockname()[1] for x in s))
')
export SLURM_CONF=$t/slurm.conf
mkdir -p "$t/state" "$t/spool"
cat >"$SLURM_CONF" <<CONF
ClusterName=risepso
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$sock,cred_expire=5
CredType=cred/munge
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
StateSaveLocation=$t/state
SlurmdSpoolDir=$t/spool
SlurmctldPidFile=$t/slurmctld.pid
SlurmdPidFile=$t/slurmd.pid
SlurmctldLogFile=$t/slurmctld.log
SlurmdLogFile=$t/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
DependencyParameters=kill_invalid_depend
SchedulerType=sched/backfill
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
KillWait=10
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld -D -i -f "$SLURM_CONF" >"$t/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$t/slurmd.out" 2>&1 &
pids+=($!)
deadline=$((SECONDS + 30))
until sinfo -h -o %T 2>/dev/null | grep -qx idle; do
  [ $SECONDS -lt $deadline ] || { echo "slurm test: the node never became idle" >&2; sinfo >&2 || true; exit 1; }
  sleep 0.2
done
echo "slurm test: $(sinfo --version) up, node $host idle"

# Wait until none of the given jobs is queued or running; fail after $1 seconds.
wait_jobs() {
  local deadline=$((SECONDS + $1))
  shift
  local ids
  ids=$(IFS=,; echo "$*")
  while squeue -h -j "$ids" 2>/dev/null | grep -q .; do
    if [ $SECONDS -ge $deadline ]; then
      echo "slurm test: jobs $ids still queued after the deadline" >&2
      squeue >&2 || true
      exit 1
    fi
    sleep 0.3
  done
}
job_state() { scontrol show job "$1" -o | grep -o 'JobState=[A-Z_]*' | head -n 1 | cut -d= -f2; }
expect_state() {
  local s
  s=$(job_state "$1")
  [ "$s" = "$2" ] || { echo "slurm test: job $1 is $s, expected $2" >&2; exit 1; }
}

export RISE_PSO=$bin
# One CPU per task on this small node (the script asks for 4).
export SBATCH_FLAGS="--cpus-per-task=1"
flags=(--runs 6 --particles 6 --iterations 6 --horizon 1 --seed 3)
"$bin" study --quiet --backend cpu --threads 1 "${flags[@]}" --out "$t/whole" --format json >"$t/whole.json"

# 1. A 1-based array (the form most users write, here with a % throttle, which changes none
#    of the task's variables) and its dependent merge.
read -r array merge < <(ARRAY=1-3%2 bash "$root/docs/slurm/submit.sh" "$t/a" "${flags[@]}")
wait_jobs 120 "$array" "$merge"
expect_state "$merge" COMPLETED
[ "$(ls "$t/a/shards")" = "$(printf '0-of-3\n1-of-3\n2-of-3')" ]
cmp "$t/whole/summary.json" "$t/a/merged/summary.json"
cmp "$t/whole/study-history.csv" "$t/a/merged/study-history.csv"
"$bin" merge "$t/a" --format json | cmp - "$t/whole.json"
echo "slurm test: 1. --array=1-3%2 and its merge job: merged == unsharded (cmp)"

# 2. A task that fails: Slurm cancels the merge, and merge names the missing runs.
cat >"$t/flaky" <<FLAKY
#!/bin/bash
if [ "\${SLURM_ARRAY_TASK_ID:-}" = 2 ]; then echo "task 2 fails on purpose" >&2; exit 3; fi
exec "$bin" "\$@"
FLAKY
chmod +x "$t/flaky"
read -r array merge < <(RISE_PSO=$t/flaky ARRAY=1-3 bash "$root/docs/slurm/submit.sh" "$t/b" "${flags[@]}")
wait_jobs 120 "$array" "$merge"
expect_state "$merge" CANCELLED
[ ! -e "$t/b/merged" ]
if "$bin" merge "$t/b" >"$t/b.out" 2>"$t/b.err"; then
  echo "slurm test: merge of an incomplete study succeeded" >&2
  exit 1
fi
grep -q "missing.*1, 4" "$t/b.err" || { cat "$t/b.err" >&2; exit 1; }
"$bin" merge "$t/b" --allow-partial --format json | grep -q '"runs":4,"of":6,"missing":\[1,4\]'
echo "slurm test: 2. a failed task: merge job $(job_state "$merge"), merge says: $(cat "$t/b.err")"

# 3. A running task requeued: SIGTERM keeps its finished runs, the requeued task resumes.
slow=(--runs 4 --runs-per-batch 1 --particles 20 --iterations 40 --horizon 5 --seed 11)
"$bin" study --quiet --backend cpu --threads 1 "${slow[@]}" --out "$t/whole-slow" >/dev/null
read -r array merge < <(ARRAY=1-2 bash "$root/docs/slurm/submit.sh" "$t/c" "${slow[@]}")
runs=$t/c/shards/0-of-2/runs.jsonl
deadline=$((SECONDS + 60))
until [ -s "$runs" ]; do
  [ $SECONDS -lt $deadline ] || { echo "slurm test: task 1 never finished a run" >&2; exit 1; }
  sleep 0.1
done
before=$(grep -c . "$runs")
scontrol requeue "${array}_1"
wait_jobs 180 "$array" "$merge"
expect_state "$merge" COMPLETED
grep -q "stopped by SIGTERM" "$t/c/slurm-${array}_1.out" || { cat "$t/c/slurm-${array}_1.out" >&2; exit 1; }
cmp "$t/whole-slow/summary.json" "$t/c/merged/summary.json"
echo "slurm test: 3. task ${array}_1 requeued after $before finished run(s): stopped by SIGTERM, resumed, merged == unsharded (cmp)"
echo "slurm test: passed against $(sinfo --version)"
