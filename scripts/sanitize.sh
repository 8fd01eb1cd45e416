#!/usr/bin/env bash
# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer (clang), in
# build-asan: any report fails its test. The trainer (LibTorch, not instrumented) is left
# out; its code runs in the main build's tests. The same build has the libFuzzer targets
# (WAYMARK_FUZZ: coverage hooks are inert outside a fuzzer), which scripts/fuzz.sh can run
# with WAYMARK_FUZZ_BUILD=build-asan FUZZ_REBUILD=0.
#   scripts/sanitize.sh              configure, build, run the tests (less the repeats below)
#   scripts/sanitize.sh --libraries  only the libraries' own tests (core, scene, motion,
#                                    planning, collision, diffusion) and the fuzzers: what
#                                    parses untrusted input and does the geometry, in a third
#                                    of the time (scripts/dev.sh test, CI); the pipeline and
#                                    command-line tests run under the sanitizers in the full mode
#   scripts/sanitize.sh -R View      extra arguments go to ctest
set -euo pipefail
cd "$(dirname "$0")/.."
build="${WAYMARK_ASAN_BUILD:-build-asan}"
libraries=0
if [ "${1:-}" = --libraries ]; then
  libraries=1
  shift
fi
mkdir -p "$build"
# -O1 with line tables: quick to build, and reports carry file:line. No NDEBUG: the
# assertions of CGAL and Eigen stay on too.
CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" -DWAYMARK_SANITIZE=ON -DWAYMARK_FUZZ=ON \
  -DWAYMARK_TRAINING=OFF -DWAYMARK_BUILD_BENCH=OFF -DWAYMARK_WERROR=OFF > "$build/configure.log" 2>&1 ||
  { cat "$build/configure.log"; exit 1; }
lib_tests=(test_core test_scene test_motion test_planning test_collision test_diffusion)
if [ $libraries = 1 ]; then
  cmake --build "$build" -j "${WAYMARK_JOBS:-2}" --target "${lib_tests[@]}" fuzzers
else
  cmake --build "$build" -j "${WAYMARK_JOBS:-2}"
fi
# detect_leaks: LeakSanitizer too; halt_on_error: the first report ends the test.
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:abort_on_error=0:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
# The Moving AI tests run every 30th of their 15,930 scenarios here, and the tests that read
# every SAMP take every 4th (the same code paths; at 10th and every take they took 79 and 62 s under ASan in a CI run
# beside other work, 19 and 11 s at these strides).
export WAYMARK_TEST_SCENARIO_STRIDE="${WAYMARK_TEST_SCENARIO_STRIDE:-30}"
export WAYMARK_TEST_TAKE_STRIDE="${WAYMARK_TEST_TAKE_STRIDE:-4}"
# Left out here (they run in the main build): tests that only repeat, several times over,
# runs other tests make once under the sanitizers too — the determinism repeats (generate,
# view and check three times each; the same seed on one and two threads), the guidance
# statistics (16 samples in the cluttered room: a check of the models, not of memory), best
# of N (the same generate twice, 257 s under ASan), path guidance against milestones-only
# (the same, 4 samples each: a check of the method; every generate test runs its code).
# Under ASan they took 310 s of test time of 640; their code paths stay covered.
exclude="^(Determinism\.|Generate\.SameSeedGivesByteIdenticalOutputsOnOneAndTwoThreads|Generate\.GuidanceKeepsMilestonesNearTheGuideAndCutsObstacleFrames|Generate\.KeepWritesTheBestSamplesOfTheBatchRanked|Generate\.PathGuidanceKeepsRootsNearThePathAndHalvesObstacleFrames)"
if [ $# -eq 0 ]; then set -- -E "$exclude"; fi
# Tests are labelled with their binary (tests/CMakeLists.txt).
if [ $libraries = 1 ]; then set -- "$@" -L "^($(IFS='|'; echo "${lib_tests[*]}"))\$"; fi
ctest --test-dir "$build" -j "${WAYMARK_JOBS:-2}" --output-on-failure --timeout 1800 "$@"
