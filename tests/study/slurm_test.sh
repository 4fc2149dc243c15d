#!/usr/bin/env bash
# ctest study_slurm_array: a real single-node SLURM (examples/slurm/start-local-slurm.sh,
# which installs slurmctld/slurmd/munge when missing), paper-quick.yaml as a 4-task
# job array plus the merge job, then the merged rows must equal a single-process
# run's exactly. Any failure to start SLURM fails the test: it never skips.
#   slurm_test.sh REGLAB_CLI SOURCE_DIR WORK_DIR
set -euo pipefail
REGLAB=$(realpath "$1"); SRC=$(realpath "$2"); WORK=$(realpath -m "$3")
SLURM_DIR="$SRC/examples/slurm"
export SLURM_LOCAL_DIR=${SLURM_LOCAL_DIR:-/tmp/reglab-slurm-test}
STUDY="$SRC/pipelines/studies/paper-quick.yaml"
rm -rf "$WORK"; mkdir -p "$WORK"
trap '"$SLURM_DIR/stop-local-slurm.sh" || true' EXIT
if ! "$SLURM_DIR/start-local-slurm.sh"; then
  echo "FAIL: SLURM could not start (see the log above); this test does not skip" >&2; exit 1
fi
source "$SLURM_LOCAL_DIR/env.sh"

t0=$(date +%s)
read -r array merge < <(REGLAB="$REGLAB" "$SLURM_DIR/submit.sh" "$STUDY" "$WORK/array" 4)
echo "submitted array $array, merge $merge"
# while SLURM works, the reference: one process, every cell
"$REGLAB" -q study "$STUDY" -o "$WORK/single" --jobs 1
for i in $(seq 1 3000); do   # bounded wait (10 min): no job of ours left in the queue
  [ -z "$(squeue -h -j "$array,$merge" 2>/dev/null)" ] && break
  sleep 0.2
done
[ -z "$(squeue -h -j "$array,$merge")" ] || { echo "FAIL: jobs still queued"; squeue; exit 1; }
echo "SLURM jobs done after $(( $(date +%s) - t0 )) s"
bad=$(scontrol -o show job "$array" | grep -v 'JobState=COMPLETED' || true)
bad+=$(scontrol -o show job "$merge" | grep -v 'JobState=COMPLETED' || true)
if [ -n "$bad" ]; then
  echo "FAIL: jobs not completed:"; echo "$bad"; tail -n 20 "$WORK"/array/slurm-*.out; exit 1
fi
for i in 0 1 2 3; do
  n=$(sqlite3 "$WORK/array/shard-$i/results.sqlite" "select count(*) from cells")
  echo "shard $i: $n cells"; [ "$n" -gt 0 ] || { echo "FAIL: shard $i ran no cell"; exit 1; }
done
dump() { sqlite3 "$1" "select c.id, c.status, r.n, r.metric, printf('%.17g', r.x), printf('%.17g', r.value)
                      from cells c left join rows r on r.cell = c.id order by c.id, r.n"; }
dump "$WORK/array/merged/results.sqlite" > "$WORK/merged.txt"
dump "$WORK/single/results.sqlite" > "$WORK/single.txt"
[ -s "$WORK/single.txt" ] || { echo "FAIL: the single-process run has no rows"; exit 1; }
if ! diff -q "$WORK/merged.txt" "$WORK/single.txt" >/dev/null; then
  echo "FAIL: merged shards differ from the single-process run:"; diff "$WORK/merged.txt" "$WORK/single.txt" | head -20
  exit 1
fi
echo "PASS: $(wc -l < "$WORK/single.txt") rows identical; $(sqlite3 "$WORK/single/results.sqlite" "select count(*) from cells") cells"
