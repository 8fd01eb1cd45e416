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
# 2026-12-21 on the file before its fix). With x86-64-v4 in the list, skylake-avx512 builds the
# libraries only (the same vector macros, hence the same Eigen packet code, in the tests).
#   scripts/check-isa.sh [ARCH ...]   default: haswell (AVX2 + FMA) skylake-avx512 x86-64-v4
# Builds in build-isa-ARCH (Release, no benchmarks, viewer or trainer). An ARCH whose
# vector extensions (the SSE/AVX/FMA/F16C macros Eigen chooses its packet code by) are this
# machine's own is skipped: the main -Werror build (-march=native) compiled those code paths
# (WAYMARK_ISA_ALL=1 builds it anyway).
set -euo pipefail
cd "$(dirname "$0")/.."
archs=("$@")
if [ ${#archs[@]} -eq 0 ]; then archs=(haswell skylake-avx512 x86-64-v4); fi
cxx=${CXX:-c++}
vector_isa() { "$cxx" -march="$1" -dM -E -x c++ /dev/null | grep -oE '__(SSE[0-9_]*|SSSE3|AVX[0-9A-Z_]*|FMA|F16C)__' | sort | tr '\n' ' '; }
native=$(vector_isa native)
tests="test_scene test_planning test_pipeline test_motion test_collision test_core test_diffusion"
for arch in "${archs[@]}"; do
  dir="build-isa-$arch"
  if [ "${WAYMARK_ISA_ALL:-0}" != 1 ] && [ "$(vector_isa "$arch")" = "$native" ]; then
    echo "check-isa: -march=$arch: skipped, the vector extensions of this machine (-march=native: $native) — the main build compiled these code paths"
    continue
  fi
  start=$(date +%s)
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DWAYMARK_ARCH="$arch" -DWAYMARK_WERROR=ON \
    -DWAYMARK_BUILD_TESTS=ON -DWAYMARK_BUILD_BENCH=OFF -DWAYMARK_VIEWER=OFF -DWAYMARK_TRAINING=OFF > "$dir.configure.log" 2>&1 ||
    { cat "$dir.configure.log"; exit 1; }
  # skylake-avx512 has x86-64-v4's vector macros (the same Eigen packet code) with Intel's
  # 256-bit tuning: its libraries are built, its tests left to x86-64-v4 (CI time; ~2.5 min).
  targets="waymark_pipeline $tests"
  what="every library and library test"
  if [ "$arch" = skylake-avx512 ] && [[ " ${archs[*]} " == *" x86-64-v4 "* ]]; then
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
