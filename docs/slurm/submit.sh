#!/bin/bash
# Submits a rise-pso study array and a merge job that runs once every task has succeeded
# (--dependency=afterok); if a task fails, Slurm cancels the merge (kill_invalid_depend or
# --kill-on-invalid-dep) and `rise-pso merge OUT_DIR` names the missing runs.
#
#   docs/slurm/submit.sh OUT_DIR --runs 256 [study flags...]
#
# Environment: ARRAY (default 1-8) the array's indices, SCRIPT (default study.sbatch beside
# this file; study-gpu.sbatch for GPUs), RISE_PSO (default rise-pso on PATH), SBATCH_FLAGS
# (extra sbatch flags for both jobs, e.g. "--partition=short --account=me").
# Prints the two job IDs: the array's, then the merge's. The merged summary lands in
# OUT_DIR/merged/ (summary.json, study-history.csv, fig3-study.svg/png).
set -euo pipefail
if [ $# -lt 1 ]; then
  echo "usage: submit.sh OUT_DIR [study flags...]" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
out=$1
shift
mkdir -p "$out"
rise=${RISE_PSO:-rise-pso}
# shellcheck disable=SC2086 # SBATCH_FLAGS is a list of flags
array=$(sbatch --parsable ${SBATCH_FLAGS:-} --array="${ARRAY:-1-8}" \
  --output="$out/slurm-%A_%a.out" --open-mode=append "${SCRIPT:-$here/study.sbatch}" "$out" "$@")
array=${array%%;*}
# shellcheck disable=SC2086
merge=$(sbatch --parsable ${SBATCH_FLAGS:-} --job-name=rise-pso-merge \
  --dependency="afterok:$array" --kill-on-invalid-dep=yes --output="$out/slurm-merge-%j.out" \
  --wrap="exec $(printf '%q' "$rise") merge --quiet $(printf '%q' "$out") --out $(printf '%q' "$out/merged")")
merge=${merge%%;*}
echo "$array $merge"
