#!/usr/bin/env bash
# Compiles every Waymark library (the Eigen-heavy code: scene, motion, diffusion, collision,
# planning, pipeline; not the command-line files, which hold CLI11 and little math) and the
# library tests (their own code at -O1, where GCC inlines Eigen's packet code differently: a
# false AVX-512 warning in tests/motion/metrics_test.cpp failed the build on a Zen 4 machine
# while the libraries passed) with -Werror for other instruction sets than this machine's, so a
# GCC warning that only one ISA's code path raises (GCC 12 reports false -Warray-bounds and
# -Wmaybe-uninitialized positives inside Eigen's packet code that depend on -march) fails
# here, not on a user's machine. Nothing is run: the binaries need that CPU. x86-64-v4 is the
# same AVX-512 set as skylake-avx512 with generic tuning, which prefers 512-bit vectors (as
# -march=native does on AMD Zen 4) where skylake-avx512's tuning prefers 256: that false
# warning in metrics_test.cpp appears with x86-64-v4 and not with skylake-avx512 (measured
# 2026-12-21 on the file before its fix). Where x86-64-v4 is built, skylake-avx512 builds the
# libraries only (the same vector macros, hence the same Eigen packet code, in the tests).
#   scripts/check-isa.sh [ARCH ...]   default: haswell (AVX2 + FMA) skylake-avx512 x86-64-v4
# Builds in build-isa-ARCH (Release, no benchmarks, viewer or trainer). An ARCH that compiles
# as this machine does is skipped — the main -Werror build (-march=native) compiled those code
# paths (WAYMARK_ISA_ALL=1 builds it anyway): the same vector extensions Eigen chooses its
# packet code by (Eigen 3.4 reads SSE2 … SSE4_2, AVX, AVX2, FMA, F16C, AVX512F, AVX512DQ and
# AVX512ER; its AVX512BF16 path serves Eigen::bfloat16 alone, which Waymark does not use, so the
# extra AVX-512 extensions of a Zen 4 or Ice Lake do not count) and the same preferred vector
# width (whether GCC vectorizes a plain loop with 512-bit registers: x86-64-v4 and -march=native
# on AMD Zen 4 with GCC 12 do, skylake-avx512 and Intel's -march=native do not). On a Zen 4 CI
# machine this skips x86-64-v4, whose one known warning (metrics_test.cpp, above) the native
# build raised too, and builds skylake-avx512's tests instead (about 4 minutes of CI).
set -euo pipefail
cd "$(dirname "$0")/.."
archs=("$@")
if [ ${#archs[@]} -eq 0 ]; then archs=(haswell skylake-avx512 x86-64-v4); fi
cxx=${CXX:-c++}
eigen_isa() {
  "$cxx" -march="$1" -dM -E -x c++ /dev/null | grep -oE '__(SSE[0-9_]*|SSSE3|AVX|AVX2|FMA|F16C|AVX512F|AVX512DQ|AVX512ER)__' |
    sort | tr '\n' ' '
}
vector_width() {
  printf 'void f(float* __restrict a, const float* __restrict b, int n) { for (int i = 0; i < n; ++i) a[i] += 2.0f * b[i]; }\n' |
    "$cxx" -O3 -march="$1" -S -o - -x c++ - | grep -q zmm && echo 512 || echo 256
}
native="$(eigen_isa native)$(vector_width native)-bit"
built=()
for arch in "${archs[@]}"; do
  if [ "${WAYMARK_ISA_ALL:-0}" != 1 ] && [ "$(eigen_isa "$arch")$(vector_width "$arch")-bit" = "$native" ]; then
    echo "check-isa: -march=$arch: skipped, it compiles as this machine does (-march=native: $native) — the main build compiled these code paths"
  else
    built+=("$arch")
  fi
done
tests="test_scene test_planning test_pipeline test_motion test_collision test_core test_diffusion"
for arch in "${built[@]}"; do
  dir="build-isa-$arch"
  start=$(date +%s)
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DWAYMARK_ARCH="$arch" -DWAYMARK_WERROR=ON \
    -DWAYMARK_BUILD_TESTS=ON -DWAYMARK_BUILD_BENCH=OFF -DWAYMARK_VIEWER=OFF -DWAYMARK_TRAINING=OFF > "$dir.configure.log" 2>&1 ||
    { cat "$dir.configure.log"; exit 1; }
  # skylake-avx512 has x86-64-v4's vector macros (the same Eigen packet code) with Intel's
  # 256-bit tuning: where x86-64-v4 is built too its libraries are built, its tests left to
  # x86-64-v4 (CI time; ~2.5 min); where x86-64-v4 is skipped (this machine compiles as it
  # does) skylake-avx512 builds the tests too.
  targets="waymark_pipeline $tests"
  what="every library and library test"
  if [ "$arch" = skylake-avx512 ] && [[ " ${built[*]} " == *" x86-64-v4 "* ]]; then
    targets=waymark_pipeline
    what="every library (its tests: x86-64-v4)"
  fi
  if ! cmake --build "$dir" -j "${WAYMARK_JOBS:-2}" --target $targets > "$dir.log" 2>&1; then
    grep -E "error|warning" "$dir.log" | head -40 || true
    echo "check-isa: -march=$arch: the build fails with -Werror (full log: $dir.log)" >&2
    exit 1
  fi
  echo "check-isa: -march=$arch: $what compiles warning-free ($(( $(date +%s) - start )) s)"
done
