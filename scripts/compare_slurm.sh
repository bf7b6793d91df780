#!/usr/bin/env bash
# A compare sweep as a Slurm job array, one shard per array task, then the merge:
#   sbatch --array=1-16 scripts/compare_slurm.sh config/compare_paper.yaml runs/paper
#   # when the array is done (or chain it: sbatch --dependency=afterok:JOBID ...):
#   build/bin/tcmpc-ibvs compare-merge runs/paper/shard-* --out runs/paper
# Each task runs `compare --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT` on the cores
# Slurm gave it. The shards are deterministic slices, so the merged table is the same bytes
# as one unsharded run.
#SBATCH --job-name=tcmpc-compare
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
CONFIG=${1:?usage: sbatch --array=1-N compare_slurm.sh CONFIG OUT}
OUT=${2:?usage: sbatch --array=1-N compare_slurm.sh CONFIG OUT}
: "${SLURM_ARRAY_TASK_ID:?run it with sbatch --array=1-N}"
: "${SLURM_ARRAY_TASK_COUNT:?run it with sbatch --array=1-N}"
cd "${SLURM_SUBMIT_DIR:-$(dirname "$0")/..}"
exec build/bin/tcmpc-ibvs compare --config "$CONFIG" \
  --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --no-plots -q --out "$OUT/shard-$SLURM_ARRAY_TASK_ID"
