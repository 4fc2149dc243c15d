#!/usr/bin/env bash
# Each stage of the shipped pipelines against its floor (issue 20): the table of
# build/bin/reglab_bench_stage_floor (what each floor is: bench/stage_floor.cpp).
#   Usage: bench/stage_floor.sh [REPEAT] [--threads N] [PIPELINE...]
#   default: 3 runs of pipelines/default.yaml and pipelines/paper-best.yaml
#   BEFORE=DIR  first the same table with another build's plugin folder (e.g. a
#               checkout of main's build/lib/reglab/plugins): before and after in
#               one command, on the same machine load
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-build/bin/reglab_bench_stage_floor}
[ -x "$BIN" ] || { echo "build first: scripts/build (target reglab_bench_stage_floor)" >&2; exit 2; }
# the stages run as `reglab run` runs them: with the malloc tunables it sets
# (cli/huge_pages.cpp, kAdd; the heap on transparent huge pages), unless the
# caller set GLIBC_TUNABLES or REGLAB_HUGE_PAGES=0
if [ -z "${GLIBC_TUNABLES:-}" ] && [ "${REGLAB_HUGE_PAGES:-1}" != 0 ]; then
  export GLIBC_TUNABLES=glibc.malloc.hugetlb=1:glibc.malloc.top_pad=67108864:glibc.malloc.mmap_threshold=33554432
fi
REPEAT=${1:-3}
shift || true
if [ -n "${BEFORE:-}" ]; then
  echo "== before: $BEFORE"
  "$BIN" --repeat "$REPEAT" --plugins "$BEFORE" "$@"
  echo
  echo "== after: this build"
fi
exec "$BIN" --repeat "$REPEAT" "$@"
