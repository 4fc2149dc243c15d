#!/usr/bin/env bash
# Submits a study as an N-task job array plus the merge step that waits for it.
#   examples/slurm/submit.sh STUDY.yaml OUT N [MAX_RUNNING]
# MAX_RUNNING caps the tasks running at once (sbatch --array=0-(N-1)%MAX_RUNNING),
# e.g. 1 to run the shards one after another on a machine shared with other work.
# Prints the two job ids. Set REGLAB to the reglab binary if it is not on PATH.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
STUDY=$(realpath "$1"); OUT=$(realpath -m "$2"); N=$3
LIMIT=${4:+%$4}
mkdir -p "$OUT"
export REGLAB=${REGLAB:-reglab}
array=$(sbatch --parsable --export=ALL --array=0-$((N-1))$LIMIT --chdir="$OUT" "$HERE/study-array.sbatch" "$STUDY" "$OUT")
merge=$(sbatch --parsable --export=ALL --dependency=afterok:"$array" --chdir="$OUT" "$HERE/merge.sbatch" "$OUT")
echo "$array $merge"
