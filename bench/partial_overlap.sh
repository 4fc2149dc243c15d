#!/usr/bin/env bash
# Partial-overlap benchmark (issue 8): the given pipelines against Open3D's tutorial
# pipeline on neighbouring simulated Kinect V2 views (built-in room and the real
# scanned mesh frag_115, 15/30/45 degrees apart), real consecutive captures (loop
# consistency, agreement with Open3D) and real scans moved by 40 deg + 1.5 m.
#   Usage: bench/partial_overlap.sh [RUNS] [PIPELINE...]
#   default: 1 run of pipelines/default.yaml, pipelines/paper-best.yaml and
#   pipelines/accurate.yaml (the default at 1 cm: what the default's speed costs);
#   PAIRS=REGEX keeps the pairs whose name matches (e.g. PAIRS='frag|capture')
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-1}
shift || true
PIPELINES=("$@")
[ ${#PIPELINES[@]} -gt 0 ] || PIPELINES=(pipelines/default.yaml pipelines/paper-best.yaml pipelines/accurate.yaml)
REGLAB=${REGLAB:-build/bin/reglab}
[ -x "$REGLAB" ] || { echo "build first: scripts/build" >&2; exit 2; }
exec /usr/bin/python3 bench/partial_overlap.py "$REGLAB" "$RUNS" "${PIPELINES[@]}"
