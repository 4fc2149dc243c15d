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
# (the binary starts as `reglab run` does, with its malloc tunables: cli/huge_pages.cpp;
# REGLAB_HUGE_PAGES=0 for glibc's defaults; its header line says which)
REPEAT=${1:-3}
shift || true
if [ -n "${BEFORE:-}" ]; then
  echo "== before: $BEFORE"
  "$BIN" --repeat "$REPEAT" --plugins "$BEFORE" "$@"
  echo
  echo "== after: this build"
fi
exec "$BIN" --repeat "$REPEAT" "$@"
