#!/bin/bash
# A rise-pso study as a Slurm job array, one GPU per task: the same as study.sbatch with
# --backend gpu. Each task's swarms share one batch per iteration on its GPU, so give a task
# many runs (--runs-per-batch, default 64) rather than many tasks few runs.
#
#   sbatch --array=1-4 docs/slurm/study-gpu.sbatch OUT_DIR --runs 1024 [study flags...]
#   (or SCRIPT=docs/slurm/study-gpu.sbatch docs/slurm/submit.sh ...)
#SBATCH --job-name=rise-pso-study-gpu
#SBATCH --array=1-4
#SBATCH --gres=gpu:1
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --requeue
#SBATCH --output=rise-pso-study-%A_%a.out
set -euo pipefail
if [ $# -lt 1 ]; then
  echo "usage: sbatch --array=A-B study-gpu.sbatch OUT_DIR [study flags...]" >&2
  exit 2
fi
out=$1
shift
exec "${RISE_PSO:-rise-pso}" study --quiet --backend gpu --out "$out" --resume "$@"
