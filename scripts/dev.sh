#!/usr/bin/env bash
# The README's two quick-start commands:
#   scripts/dev.sh demo   install what is missing, build, generate motions in the bundled cluttered room
#   scripts/dev.sh test   install what is missing, build, run the whole test suite, then
#                         compile the libraries for the other x86-64 instruction sets
#                         (scripts/check-isa.sh: haswell, skylake-avx512 and x86-64-v4, -Werror), build
#                         the stand-alone trainer alone and train a tiny plan with it
#                         (scripts/train-device.sh --self-test: the GPU path, on this CPU), run
#                         the libraries' tests again under ASan + UBSan (clang, build-asan;
#                         WAYMARK_SANITIZE_ALL=1: the whole suite) and every fuzzer for 10 s
#                         (WAYMARK_QUICK=1 skips these four steps)
# demo builds in ./build for this CPU (Release, -march=native, with the LibTorch trainer;
# -j2 for 2-core machines) without -Werror: a compiler warning never stops a user's build.
# test builds the same with warnings as errors: Waymark's own code stays warning-free, and
# check-isa.sh proves it for the instruction sets of other machines too.
set -euo pipefail
cd "$(dirname "$0")/.."

mode="${1:-}"
case "$mode" in
  demo|test) ;;
  *) echo "usage: scripts/dev.sh demo|test" >&2; exit 2 ;;
esac

# Each step says how long it took (the CI target is about 25 minutes on 2 cores).
step() {
  local start=$SECONDS
  "$@"
  echo "dev.sh: $* took $((SECONDS - start)) s (total $SECONDS s)"
}

step scripts/install-deps.sh
werror=OFF
if [ "$mode" = test ]; then werror=ON; fi
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DWAYMARK_WERROR=$werror -DWAYMARK_TRAINING=ON
step cmake --build build -j "${WAYMARK_JOBS:-2}"

if [ "$mode" = demo ]; then
  build/waymark generate examples/cluttered_room/scene.json -o out/cluttered_room --samples 2
  build/waymark view out/cluttered_room
  echo "out/cluttered_room: view.html (open in a browser), sample_000.bvh (Blender), report.json, frames.csv, plan.svg"
else
  step ctest --test-dir build -j "${WAYMARK_JOBS:-2}" --output-on-failure
  if [ "${WAYMARK_QUICK:-0}" != 1 ]; then
    step scripts/check-isa.sh
    step scripts/train-device.sh --self-test
    if [ "${WAYMARK_SANITIZE_ALL:-0}" = 1 ]; then step scripts/sanitize.sh; else step scripts/sanitize.sh --libraries; fi
    WAYMARK_FUZZ_BUILD=build-asan FUZZ_REBUILD=0 step scripts/fuzz.sh "${WAYMARK_FUZZ_SECONDS:-10}"
  fi
fi
