#!/usr/bin/env bash
# Goals of issue 9 (`reglab reconstruct`), measured with the CLI timed as a whole:
#  - the paper's 2 x 2 (point-to-point / point-to-plane x with / without coarse
#    alignment), each with and without loop closure, on a 36-view 360-degree pan of
#    the built-in room and a 36-view orbit of the scanned mesh frag_115;
#  - ATE RMSE, RPE, final drift (metrics.json), time per view (wall and process CPU,
#    with the load average: the machine may be shared), where it goes per stage, and
#    peak memory (/usr/bin/time -v) for 36 and 144 views of the room pan.
# The pipeline is pipelines/sequence/paper-best.yaml (point-to-plane) and the same
# file with icp_point_to_point (written to OUT_DIR): the two refiners differ in
# nothing else, as in the paper.
#
# The runs reported for issue 9 (round 3; one scene at a time, under nice, both cores):
#   nice -n 10 bench/sequence.sh /tmp/reglab-bench-sequence
#   SCENES=frag115 MEMORY=0 DEGENERACY=0 nice -n 10 bench/sequence.sh /tmp/reglab-bench-frag-deg0
# (the second because ICP's degeneracy verdict failed 24-27 of the 36 frag_115 views
# with degeneracy_threshold 0.01, before the lead's change of that verdict)
# Round 4 (speed4: batched ISS3D neighbourhoods, one resolution measurement per
# cloud): before/after compared by alternating runs of the two builds on the same
# machine state, the old one copied out first (bin/reglab + lib/ keep their layout):
#   REGLAB=/tmp/base/bin/reglab SCENES=room CONFIGS=p2plane+coarse MEMORY=0 nice -n 10 bench/sequence.sh /tmp/before
#   SCENES=room CONFIGS=p2plane+coarse MEMORY=0 nice -n 10 bench/sequence.sh /tmp/after
# Figures measured with this benchmark that the sequence engine's comments rely on
# (moved here from reglab/engine/sequence/*.hpp, issue 18):
#  - the degenerate prior (SequenceOptions::degenerate_prior_m): a wrong velocity is
#    carried along the free motion: on the frag_115 orbit point-to-point + coarse
#    drifted 2.3 cm per view from view 1 on;
#  - the degeneracy probe (SequenceOptions::degeneracy_probe, on in a sequence): on the
#    frag_115 orbit it turned 24-27 flagged views of 36 into 3;
#  - one coarse resolution for the sequence (SequenceResult::coarse_resolution): a
#    per-frame value made the views' Nres descriptor radii differ by up to 6 % on the
#    room pan;
#  - the frame feed's one read-ahead thread (MEMORY=1): a new thread per view spread
#    the preparations' allocations over malloc's per-thread arenas and the peak grew
#    with the sequence length (433 MB at 36 views, 606 MB at 144; with one thread 434
#    and 519 MB, on the room pan).
# Usage: bench/sequence.sh [OUT_DIR]   (SCENES="room frag115" CONFIGS=... MEMORY=0|1
#        DEGENERACY=X REGLAB=path/to/reglab to narrow or vary)
set -euo pipefail
cd "$(dirname "$0")/.."
REGLAB=${REGLAB:-build/bin/reglab}
[ -x "$REGLAB" ] || { echo "build first: scripts/build" >&2; exit 2; }
OUT=${1:-/tmp/reglab-bench-sequence}
mkdir -p "$OUT"
SCENES=${SCENES:-room frag115}
THREADS=${THREADS:-2}
# name pipeline extra-flags
CONFIGS=${CONFIGS:-"p2plane+coarse p2point+coarse p2plane-nocoarse p2point-nocoarse"}
POINT_TO_PLANE=${POINT_TO_PLANE:-pipelines/sequence/paper-best.yaml}
# DEGENERACY=X sets the refiners' degeneracy_threshold (0 = off) in copies in OUT_DIR
if [ -n "${DEGENERACY:-}" ]; then
  sed "s/icp_point_to_plane: {/icp_point_to_plane: {degeneracy_threshold: $DEGENERACY, /" "$POINT_TO_PLANE" \
    > "$OUT/$(basename "$POINT_TO_PLANE" .yaml)-degeneracy$DEGENERACY.yaml"
  POINT_TO_PLANE="$OUT/$(basename "$POINT_TO_PLANE" .yaml)-degeneracy$DEGENERACY.yaml"
fi
POINT_TO_POINT="$OUT/$(basename "$POINT_TO_PLANE" .yaml)-point_to_point.yaml"
sed 's/icp_point_to_plane/icp_point_to_point/; s/^name: \(.*\)/name: \1-point_to_point/' "$POINT_TO_PLANE" > "$POINT_TO_POINT"
pipeline_of() {
  case $1 in
    p2plane*) echo "$POINT_TO_PLANE" ;;
    p2point*) echo "$POINT_TO_POINT" ;;
  esac
}
flags_of() { case $1 in *nocoarse) echo --no-coarse ;; *) echo "" ;; esac; }
data_of() {
  case $1 in
    room) echo pipelines/sequence/room-pan36.yaml ;;
    frag115) echo pipelines/sequence/frag115-orbit36.yaml ;;
  esac
}

summary="$OUT/summary.tsv"
# odometry does not depend on loop closure: one run gives both rows (metrics.json's
# odometry_metrics = without loop closure, metrics = after the pose graph)
# s/view: the odometry's share (without loop closure) or all of it (with); CPU = process CPU time
printf 'scene\tconfig\tloop\tviews\tfailures\tfallbacks\tdegenerate\tloops\tate_cm\trpe_cm\trpe_deg\tdrift_cm\tdrift_deg\twall_s_per_view\tcpu_s_per_view\tpeak_MB\tload_before\tload_after\n' > "$summary"
stages="$OUT/stages.tsv"  # where the time per view goes (wall seconds, mean over the views)
printf 'scene\tconfig\tsource\tpreprocess\tdetect\tdescribe\talign\trefine\tloop_closure\tother\tload_avg\n' > "$stages"
run() {  # scene config loop-flag
  local scene=$1 cfg=$2 loop=$3 dir="$OUT/$1-$2-$3"
  mkdir -p "$dir"
  cut -d' ' -f1 /proc/loadavg > "$dir/load_before"
  /usr/bin/time -v "$REGLAB" reconstruct "$(pipeline_of "$cfg")" --data "$(data_of "$scene")" -o "$dir" \
    --threads "$THREADS" $(flags_of "$cfg") "--$loop" > "$dir/stdout.txt" 2> "$dir/stderr.txt" || true
  python3 - "$dir" "$scene" "$cfg" "$loop" "$summary" "$stages" <<'PY'
import json, os, re, sys
d, scene, cfg, loop, summary, stages = sys.argv[1:]
sys.stdout = open(summary, "a")
try:
    m = json.load(open(d + "/metrics.json"))
except Exception:
    print(f"{scene}\t{cfg}\t{loop}\tFAILED (see {d}/stderr.txt)"); sys.exit()
load_before = open(d + "/load_before").read().strip()
load_after = os.getloadavg()[0]
peak = re.search(r"Maximum resident set size \(kbytes\): (\d+)", open(d + "/stderr.txt").read())
loop_s = m.get("mean_loop_seconds_per_view", 0)
loop_cpu = m.get("mean_loop_cpu_seconds_per_view", 0)
for key, label in (("odometry_metrics", "without"), ("metrics", "with")):
    t = m.get(key, {})
    wall = m["mean_seconds_per_view"] - (loop_s if label == "without" else 0)
    cpu = m.get("mean_cpu_seconds_per_view", float("nan")) - (loop_cpu if label == "without" else 0)
    print("\t".join(str(x) for x in [scene, cfg, label, m["views"], m["failures"], m.get("coarse_fallbacks", 0), m.get("degenerate_views", 0),
          m["loop_edges_in_graph"] if label == "with" else 0,
          round(100 * t.get("ate_rmse_m", float("nan")), 2), round(100 * t.get("rpe_translation_rmse_m", float("nan")), 2),
          round(t.get("rpe_rotation_rmse_deg", float("nan")), 3), round(100 * t.get("final_drift_m", float("nan")), 2),
          round(t.get("final_rotation_drift_deg", float("nan")), 2), round(wall, 3), round(cpu, 3),
          round(int(peak.group(1)) / 1024) if peak else "?", load_before, round(load_after, 2)]))
st = m.get("mean_stage_seconds_per_view", {})
with open(stages, "a") as f:
    print("\t".join(str(x) for x in [scene, cfg] + [round(st.get(k, float("nan")), 3) for k in
          ("source", "preprocess", "detect", "describe", "align", "refine", "loop_closure", "other")] +
          [os.getloadavg()[0]]), file=f)
PY
  tail -2 "$summary"
}
for scene in $SCENES; do
  for cfg in $CONFIGS; do
    run "$scene" "$cfg" loop-closure
  done
done
# memory with the sequence length: 36 vs 144 views of the room, one configuration
# (MEMORY_CONFIG, default p2plane+coarse; its 36-view run is made when missing)
if [ "${MEMORY:-1}" = 1 ]; then
  mcfg=${MEMORY_CONFIG:-p2plane+coarse}
  [ -f "$OUT/room-$mcfg-loop-closure/metrics.json" ] || run room "$mcfg" loop-closure
  sed 's/views: 36/views: 144/; s/room-pan36/room-pan144/' pipelines/sequence/room-pan36.yaml > "$OUT/room-pan144.yaml"
  dir="$OUT/room144-$mcfg"
  mkdir -p "$dir"
  /usr/bin/time -v "$REGLAB" reconstruct "$(pipeline_of "$mcfg")" --data "$OUT/room-pan144.yaml" -o "$dir" \
    --threads "$THREADS" $(flags_of "$mcfg") > "$dir/stdout.txt" 2> "$dir/stderr.txt" || true
  grep -H "Maximum resident" "$OUT/room-$mcfg-loop-closure/stderr.txt" "$dir/stderr.txt" || true
  grep -H "keyframes" "$OUT/room-$mcfg-loop-closure/stdout.txt" "$dir/stdout.txt" || true
fi
echo "summary: $summary"
column -t -s $'\t' "$summary"
column -t -s $'\t' "$stages"
