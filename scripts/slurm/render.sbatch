#!/bin/bash
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --requeue
#SBATCH --output=parts/slurm-%A_%a.log
wisp render scenes/cornell-box --method wis-step --passes 16 --seed 1 --resolution 128x128 \
     --threads "$SLURM_CPUS_PER_TASK" --shard "${SLURM_ARRAY_TASK_ID}/4" -o "parts/part-${SLURM_ARRAY_TASK_ID}.exr" --quiet
# afterwards: sbatch --dependency=afterok:<jobid> --wrap "wisp merge parts/part-*.exr -o out.exr"
