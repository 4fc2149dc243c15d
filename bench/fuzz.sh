#!/usr/bin/env bash
# Runs one libFuzzer target for SECONDS on its corpus (tests/fuzz/corpus/TARGET).
#   bench/fuzz.sh TARGET SECONDS     TARGET: pcd ply yaml transform trajectory
#   REGLAB_FUZZ_NO_BUILD=1 bench/fuzz.sh ...   run the already built target
# Builds the target in build-asan/ (scripts/configure-sanitized: clang,
# REGLAB_FUZZ=ON, ASan + UBSan + coverage). New interesting inputs go to
# build-asan/corpus/TARGET; crashes to build-asan/findings/TARGET. A finding, once fixed, belongs in
# tests/fuzz/corpus/TARGET: the normal build's `fuzz_corpus.TARGET` ctest then
# runs it for ever. Prints libFuzzer's final stats line (executions, exec/s).
set -euo pipefail
cd "$(dirname "$0")/.."
target=${1:?usage: bench/fuzz.sh TARGET SECONDS}
seconds=${2:?usage: bench/fuzz.sh TARGET SECONDS}
# the sanitized build of `scripts/test --sanitize` (clang, ASan + UBSan, coverage)
BUILD_DIR=${REGLAB_ASAN_BUILD_DIR:-build-asan}
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$(pwd)}
# REGLAB_FUZZ_NO_BUILD=1: the target is already built (two ninjas must not share a build dir)
if [ "${REGLAB_FUZZ_NO_BUILD:-0}" != 1 ]; then
  scripts/configure-sanitized "$BUILD_DIR"
  cmake --build "$BUILD_DIR" -j "${JOBS:-$(nproc)}" --target "fuzz_$target"
fi
work="$BUILD_DIR/corpus/$target"
findings="$BUILD_DIR/findings/$target"
mkdir -p "$work" "$findings"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
log="$BUILD_DIR/fuzz_$target.log"
set +e
"$BUILD_DIR/bin/fuzz_$target" -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -timeout=20 \
  -artifact_prefix="$findings/" -print_final_stats=1 "$work" "tests/fuzz/corpus/$target" >"$log" 2>&1
rc=$?
set -e
grep -E "^stat::number_of_executed_units|^stat::average_exec_per_sec|^stat::new_units_added|^stat::peak_rss_mb" "$log" || true
echo "findings: $(find "$findings" -type f | wc -l) (in $findings); log: $log; libFuzzer exit $rc"
exit $rc
