#!/usr/bin/env bash
# Engine overhead: a one-cell alignment study against the same work through
# `reglab run` (capture0001 onto itself with base-2cm.yaml: preprocess both sides,
# ISS3D, SHOT, RANSAC, point-to-plane ICP). Prints wall and CPU seconds of each,
# best of N runs (default 3).   bench/study_overhead.sh [N]
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-3}
REGLAB=${REGLAB:-build/bin/reglab}
DATA=$(realpath data/pcl-pairwise/capture0001.pcd)
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
cat > "$work/one.yaml" <<YAML
reglab: 1
study: one-cell
kind: alignment
data:
  - {files: {paths: [$DATA]}, pairs: moved_copy}
transforms:
  - {none: {}}
matrix: {base: $(pwd)/pipelines/studies/base-2cm.yaml}
YAML
measure() {  # label command...
  local label=$1; shift
  local best_wall=999999 best_cpu=999999
  for i in $(seq 1 "$N"); do
    rm -rf "$work/out"
    local t0 t1 c0 c1
    t0=$(date +%s.%N); c0=$(awk '{print $14+$15+$16+$17}' /proc/$$/stat)
    "$@" >/dev/null 2>&1
    t1=$(date +%s.%N)
    # children's CPU (utime + stime of waited-for children), in clock ticks
    c1=$(awk '{print $14+$15+$16+$17}' /proc/$$/stat)
    local wall cpu
    wall=$(echo "$t1 - $t0" | bc -l); cpu=$(echo "($c1 - $c0) / $(getconf CLK_TCK)" | bc -l)
    best_wall=$(echo "if ($wall < $best_wall) $wall else $best_wall" | bc -l)
    best_cpu=$(echo "if ($cpu < $best_cpu) $cpu else $best_cpu" | bc -l)
  done
  printf "%-8s wall %.2f s  cpu %.2f s (best of %d)\n" "$label" "$best_wall" "$best_cpu" "$N"
}
measure run   "$REGLAB" run pipelines/studies/base-2cm.yaml --source "$DATA" --target "$DATA"
measure study "$REGLAB" -q study "$work/one.yaml" -o "$work/out" --jobs 1
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
