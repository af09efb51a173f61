#!/bin/bash
# Run a slidewave sweep as a Slurm job array: array task K of N runs the cases whose index
# satisfies  index % N == K - 1  (`--shard K/N`), each shard into its own folder. Case folders
# are numbered over the full case list, so shards never collide and can be merged.
#
#   sbatch --array=1-9 scripts/slurm_sweep.sh scenes/heinrich_submarine_sweep_plan.ron runs/heinrich_sweep
#
# (the array must run 1-N, as K = SLURM_ARRAY_TASK_ID; any N up to the number of cases works; --array given on the command line overrides the
# default below). When every task has finished, merge, rank and plot:
#
#   slidewave sweep collect runs/heinrich_sweep/shard_* --out runs/heinrich_sweep/all
#
# or chain it:  jid=$(sbatch --parsable --array=1-9 scripts/slurm_sweep.sh PLAN DIR)
#               sbatch --dependency=afterany:$jid --wrap "slidewave sweep collect DIR/shard_* --out DIR/all"
#
# A task that is killed (time limit, preemption) can simply be resubmitted: finished cases
# (summary.json with status ok/failed) are kept, unfinished ones are rerun from scratch.
#
#SBATCH --job-name=slidewave-sweep
#SBATCH --array=1-9
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=4
#SBATCH --time=04:00:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

PLAN=${1:?usage: sbatch --array=1-N slurm_sweep.sh PLAN.ron OUT_DIR [JOBS]}
DIR=${2:?usage: sbatch --array=1-N slurm_sweep.sh PLAN.ron OUT_DIR [JOBS]}
JOBS=${3:-1}                      # cases run at once inside one task
SLIDEWAVE=${SLIDEWAVE:-slidewave} # path to the binary, e.g. target/release/slidewave

: "${SLURM_ARRAY_TASK_ID:?run me with sbatch --array=1-N}"
: "${SLURM_ARRAY_TASK_COUNT:?run me with sbatch --array=1-N}"
# Rayon uses the CPUs Slurm gave the task; the sweep splits them over its JOBS workers.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}

mkdir -p "$DIR"
exec "$SLIDEWAVE" sweep "$PLAN" \
    --out "$DIR/shard_$SLURM_ARRAY_TASK_ID" \
    --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
    --jobs "$JOBS" --quiet
