#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (clang, ASan + UBSan) in build-fuzz and runs each.
#   scripts/fuzz.sh [SECONDS] [RUNS]     each target for SECONDS (default 30) or RUNS
#                                         executions (default: no limit), whichever ends first
#   FUZZ_TARGETS="bvh mesh" scripts/fuzz.sh 60   only some targets
# The corpus grows in build-fuzz/corpus/TARGET (seeded from fuzz/corpus/TARGET); findings
# (crash-*, leak-*, timeout-*, oom-*) land in build-fuzz/findings/TARGET and fail the run.
# Set WAYMARK_FUZZ_BUILD to reuse another build folder.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
runs="${2:--1}"
build="${WAYMARK_FUZZ_BUILD:-build-fuzz}"
targets=(${FUZZ_TARGETS:-scene_file bvh mesh safetensors assimp})

mkdir -p "$build"
if [ ! -x "$build/fuzz/fuzz_assimp" ] || [ "${FUZZ_REBUILD:-1}" = 1 ]; then
  # No NDEBUG: CGAL's and Eigen's own assertions stay on (findings in the mesh checks).
  CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -gline-tables-only" -DWAYMARK_FUZZ=ON \
    -DWAYMARK_VIEWER=OFF -DWAYMARK_BUILD_TESTS=OFF -DWAYMARK_BUILD_BENCH=OFF > "$build/configure.log" 2>&1 ||
    { cat "$build/configure.log"; exit 1; }
  cmake --build "$build" -j "${WAYMARK_JOBS:-2}" --target fuzzers
fi

# One fuzzer; its lines go to $build/fuzz_$t.out, printed in order when its batch is done.
fuzz_one() {
  local t=$1 corpus="$build/corpus/$1" findings="$build/findings/$1" log="$build/fuzz_$1.log"
  mkdir -p "$corpus" "$findings"
  cp -n fuzz/corpus/"$t"/* "$corpus"/ 2>/dev/null || true
  {
    echo "fuzz: $t for ${seconds} s (runs limit ${runs}) -> $log"
    if ! "$build/fuzz/fuzz_$t" "$corpus" -max_total_time="$seconds" -runs="$runs" -timeout=10 -rss_limit_mb=2048 \
        -malloc_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$findings/" > "$log" 2>&1; then
      echo "fuzz: $t FAILED — see $log and $findings"
      grep -E "ERROR|SUMMARY|Test unit written" "$log" | head -5 || true
      echo FAILED > "$build/fuzz_$t.status"
    else
      echo ok > "$build/fuzz_$t.status"
    fi
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "$log" | sed "s/^/  $t /" || true
  } > "$build/fuzz_$t.out" 2>&1
}

# The fuzzers are single-threaded: WAYMARK_JOBS (2) of them at a time.
jobs="${WAYMARK_JOBS:-2}"
status=0
for ((i = 0; i < ${#targets[@]}; i += jobs)); do
  batch=("${targets[@]:i:jobs}")
  for t in "${batch[@]}"; do
    rm -f "$build/fuzz_$t.status"
    fuzz_one "$t" &
  done
  wait
  for t in "${batch[@]}"; do
    cat "$build/fuzz_$t.out"
    [ "$(cat "$build/fuzz_$t.status" 2>/dev/null)" = ok ] || status=1
  done
done
exit $status
