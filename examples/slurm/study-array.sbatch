#!/usr/bin/env bash
# One shard of a study per array task:
#   sbatch --array=0-$((N-1)) study-array.sbatch STUDY.yaml OUT
# Task I runs `reglab study STUDY.yaml --shard I/N` into OUT/shard-I; N is the
# array's size. --resume makes a requeued or re-submitted task continue where it
# stopped instead of starting over (the store commits each cell exactly once).
#SBATCH --job-name=reglab-study
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
STUDY=$1
OUT=$2
REGLAB=${REGLAB:-reglab}
I=${SLURM_ARRAY_TASK_ID:?submit with sbatch --array=0-N}
N=${SLURM_ARRAY_TASK_COUNT:?submit with sbatch --array=0-N}
JOBS=${SLURM_CPUS_PER_TASK:-1}
mkdir -p "$OUT"
# --threads: the task's CPUs, not the node's (without cgroups a task sees every core)
exec "$REGLAB" --threads "$JOBS" study "$STUDY" -o "$OUT/shard-$I" --shard "$I/$N" --jobs "$JOBS" --resume
