#!/usr/bin/env bash
# --jobs 1 against --jobs 2 on one study: wall seconds, cells/s, and whether the
# rows are identical.   bench/study_jobs.sh [STUDY.yaml]   (default paper-quick)
set -euo pipefail
cd "$(dirname "$0")/.."
REGLAB=${REGLAB:-build/bin/reglab}
STUDY=${1:-pipelines/studies/paper-quick.yaml}
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
for j in 1 2; do
  t0=$(date +%s.%N)
  "$REGLAB" -q study "$STUDY" -o "$work/j$j" --jobs "$j" >/dev/null
  t1=$(date +%s.%N)
  n=$(sqlite3 "$work/j$j/results.sqlite" "select count(*) from cells")
  python3 -c "print(f'--jobs $j: {$t1 - $t0:.1f} s wall, $n cells, {$n / ($t1 - $t0):.3f} cells/s')"
  # where the time goes (manifest.json: cell seconds summed over workers, per stage)
  python3 - "$work/j$j/manifest.json" <<'PY'
import json, sys
for name, e in json.load(open(sys.argv[1])).get("experiments_time", {}).items():
    stages = ", ".join(f"{k} {v:.1f}" for k, v in e["stage_seconds"].items())
    print(f"  {name} ({e['kind']}): {e['cells']} cells, {e['cell_seconds']:.1f} cell-s ({stages})")
PY
  sqlite3 "$work/j$j/results.sqlite" "select cell, n, metric, printf('%.17g', x), printf('%.17g', value) from rows order by cell, n" > "$work/rows$j"
done
cmp -s "$work/rows1" "$work/rows2" && echo "rows identical" || echo "ROWS DIFFER"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
