#!/bin/bash
# A rise-pso study as a Slurm job array on CPUs: every task runs the same command, and its
# shard is its position in the array (so --array=0-7, 1-8 and 10-24:2 all work). Every task
# writes into OUT_DIR/shards/I-of-N/ of the same OUT_DIR. --resume makes a requeued or
# restarted task skip the runs it already finished.
#
#   sbatch --array=1-8 docs/slurm/study.sbatch OUT_DIR --runs 256 [study flags...]
#   (or docs/slurm/submit.sh, which also queues the merge)
#
# Size the array: each task does about R/N runs; one run takes about particles × iterations ×
# (T/dt) / (particle-steps per second of one task) — measure it with `rise-pso bench` on a node.
#SBATCH --job-name=rise-pso-study
#SBATCH --array=1-8
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --requeue
#SBATCH --output=rise-pso-study-%A_%a.out
set -euo pipefail
if [ $# -lt 1 ]; then
  echo "usage: sbatch --array=A-B study.sbatch OUT_DIR [study flags...]" >&2
  exit 2
fi
out=$1
shift
# exec: the study itself receives Slurm's SIGTERM (preemption, requeue, time limit), saves the
# finished runs and exits non-zero.
exec "${RISE_PSO:-rise-pso}" study --quiet --backend cpu --threads "${SLURM_CPUS_PER_TASK:-1}" \
  --out "$out" --resume "$@"
