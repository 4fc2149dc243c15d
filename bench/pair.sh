#!/usr/bin/env bash
# Times `reglab run` on capture0001 against its moved copy (40 deg about z + 0.5 m,
# 1 cm voxel) and, in the same command, Open3D's FPFH + RANSAC + point-to-plane ICP
# on the same pair at the same voxel size. Reports the median of RUNS runs of each,
# both errors and the speed ratio.   Usage: bench/pair.sh [PIPELINE] [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
PIPELINE=${1:-pipelines/iss3d-fpfh-ransac-icp_plane.yaml}
RUNS=${2:-5}
. bench/common.sh
bench_setup 40 0.5

for i in $(seq "$RUNS"); do
  # interleaved so both see the same machine load
  "$REGLAB" -q run "$PIPELINE" --source "$DATA" --target "$work/moved.pcd" --truth "$work/truth.txt" --json \
    > "$work/reglab_$i.json" || true
  /usr/bin/python3 bench/open3d_pair.py "$DATA" "$work/moved.pcd" "$work/truth.txt" 0.01 > "$work/open3d_$i.json"
done
/usr/bin/python3 - "$work" "$RUNS" "$PIPELINE" <<'PY'
import json, statistics, sys
work, runs, pipeline = sys.argv[1], int(sys.argv[2]), sys.argv[3]
r = [json.load(open(f"{work}/reglab_{i}.json")) for i in range(1, runs + 1)]
o = [json.load(open(f"{work}/open3d_{i}.json")) for i in range(1, runs + 1)]
rt = statistics.median(x["timings_s"]["total"] for x in r)
ot = statistics.median(x["seconds"] for x in o)
print(f"pair: capture0001 vs itself moved by 40 deg about z + 0.5 m, voxel 1 cm, median of {runs} runs")
print(f"{'':10s} {'seconds':>8s} {'rot err deg':>12s} {'trans err m':>12s}  detail")
stages = ", ".join(f"{k} {statistics.median(x['timings_s'][k] for x in r):.3f}" for k in r[0]["timings_s"] if k != "total")
print(f"{'reglab':10s} {rt:8.3f} {max(x['rotation_error_deg'] for x in r):12.4f} {max(x['translation_error_m'] for x in r):12.5f}  {pipeline}: {stages}")
print(f"{'open3d':10s} {ot:8.3f} {max(x['rotation_error_deg'] for x in o):12.4f} {max(x['translation_error_m'] for x in o):12.5f}  "
      f"features {statistics.median(x['features_s'] for x in o):.3f}, ransac {statistics.median(x['ransac_s'] for x in o):.3f}, icp {statistics.median(x['icp_s'] for x in o):.3f}")
print(f"speed ratio open3d/reglab: {ot / rt:.2f}x  (errors are the worst of the runs; seconds exclude file I/O in both)")
PY
