#!/usr/bin/env bash
# The merge step: joins the shards of study-array.sbatch into OUT/merged.
#   sbatch --dependency=afterok:ARRAY_JOB_ID merge.sbatch OUT
# reglab merge refuses shards of another study, conflicting duplicates and
# missing cells (it names them), so a merged output is a complete study.
#SBATCH --job-name=reglab-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-merge-%j.out
set -euo pipefail
OUT=$1
REGLAB=${REGLAB:-reglab}
exec "$REGLAB" -q merge "$OUT"/shard-* -o "$OUT/merged"
