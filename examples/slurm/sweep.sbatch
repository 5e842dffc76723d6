#!/usr/bin/env bash
# A `world-server sweep` split over a Slurm job array: task I of N runs `--shard I/N` into
# $OUT/shard-I; `sweep.sbatch merge` (a second job, after the array) merges the shards into
# $OUT/merged: runs.csv, the plots and the table, the same as one unsharded sweep.
#
#   jid=$(sbatch --parsable examples/slurm/sweep.sbatch)
#   sbatch --dependency=afterok:$jid --job-name=rdv-merge --wrap "examples/slurm/sweep.sbatch merge"
#
# Submit from the repository root (the paths below are relative to it) after `cargo build
# --release`, or set WORLD_SERVER. Change the sweep with the environment (sbatch passes it
# on): SCENARIO, OUT, SWEEP_ARGS (the sweep's axes and settings), e.g.
#   SWEEP_ARGS="--controllers nsb,robust-nsb --seeds 1..100 --noise 0,0.1,0.2" sbatch ...
# Any number of tasks works (`--array=1-N`, or a range with a step): a task's shard is its
# position in the array, and a point's shard depends on the point's index alone.
#
#SBATCH --job-name=rdv-sweep
#SBATCH --array=1-8
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

WORLD_SERVER=${WORLD_SERVER:-target/release/world-server}
SCENARIO=${SCENARIO:-scenarios/fig7-modified-swarm.toml}
OUT=${OUT:-sweeps/cluster}
SWEEP_ARGS=${SWEEP_ARGS:---controllers nsb,modified-nsb:clockwise,robust-nsb --seeds 1..20 --delay-ticks 0,5,20,50 --duration 120}

if [[ ${1:-} == merge ]]; then
    exec "$WORLD_SERVER" sweep merge "$OUT"/shard-* --out "$OUT/merged"
fi

: "${SLURM_ARRAY_TASK_ID:?run as a Slurm job array (sbatch), or set SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT}"
: "${SLURM_ARRAY_TASK_COUNT:?Slurm sets it for job arrays; set it to the number of tasks}"
# Slurm array ids may start anywhere and step: the shard is the task's position, from 1.
step=${SLURM_ARRAY_TASK_STEP:-1}
index=$(( (SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-1}) / step + 1 ))
count=$SLURM_ARRAY_TASK_COUNT

read -r -a sweep_args <<< "$SWEEP_ARGS"
launch=()
if command -v srun > /dev/null; then
    launch=(srun --ntasks=1)
fi
mkdir -p "$OUT"
"${launch[@]}" "$WORLD_SERVER" sweep "$SCENARIO" "${sweep_args[@]}" \
    --shard "$index/$count" --jobs "${SLURM_CPUS_PER_TASK:-1}" --quiet --out "$OUT/shard-$index"
