#!/usr/bin/env bash
# Times every pipeline of pipelines/paper/ (the sixteen detector x descriptor x
# refiner combinations, plus paper-best) on one Kinect pair: capture0001
# (307200 points, ~83k after the 1 cm voxel grid) against itself moved by
# DEG degrees about z and TX metres along x. Prints per-stage seconds (detect and
# describe are per frame: the longer of the two frames, which run concurrently)
# and the errors against the ground truth.       Usage: bench/matrix.sh [DEG] [TX]
set -euo pipefail
cd "$(dirname "$0")/.."
DEG=${1:-40}
TX=${2:-0.5}
. bench/common.sh
bench_setup "$DEG" "$TX"
printf "%-36s %6s %6s %7s %8s %6s %7s %7s %9s %9s %s\n" pipeline kp_src kp_tgt prep_s detect_s desc_s align_s refine_s rre_deg rte_cm converged
for p in pipelines/paper/*.yaml pipelines/paper-best.yaml; do
  "$REGLAB" -q run "$p" --source "$DATA" --target "$work/moved.pcd" --truth "$work/truth.txt" --json > "$work/r.json" || true
  /usr/bin/python3 - "$work/r.json" "$(basename "$p" .yaml)" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
except Exception:
    print(f"{sys.argv[2]:36s} failed to run"); sys.exit(0)
t = r["timings_s"]
print(f"{sys.argv[2]:36s} {r['source_keypoints']:6d} {r['target_keypoints']:6d} {t['preprocess']:7.2f} {t.get('detect', 0):8.2f} "
      f"{t.get('describe', 0):6.2f} {t.get('align', 0):7.3f} {t.get('refine', 0):7.2f} {r['rotation_error_deg']:9.4f} "
      f"{100 * r['translation_error_m']:9.3f} {r['converged']}")
PY
done
