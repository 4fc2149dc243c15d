# Sourced by the bench scripts: the reglab binary, capture0001 and a scratch
# folder holding its copy moved by DEG degrees about z and TX metres along x.
#   bench_setup DEG TX   ->  $REGLAB, $DATA, $work/moved.pcd, $work/truth.txt
bench_setup() {
  REGLAB=${REGLAB:-build/bin/reglab}
  DATA=data/pcl-pairwise/capture0001.pcd
  [ -x "$REGLAB" ] || { echo "build first: scripts/build" >&2; exit 2; }
  [ -f "$DATA" ] || { echo "missing $DATA" >&2; exit 2; }
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  /usr/bin/python3 bench/make_moved.py "$DATA" "$work/moved.pcd" "$work/truth.txt" "$1" "$2"
}
