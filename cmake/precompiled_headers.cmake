# Precompiled headers (WAYMARK_PCH, GCC): every file parses the standard library, Eigen and
# nlohmann-json again (GoogleTest too in the tests), 2-4 s of a 5-20 s compile at -O3
# (motion/ and diffusion/: 181 → 155 s on one core; a test file 12.3 → 9.2 s). The set is
# compiled once for the libraries and once for the tests, and the other targets reuse it
# (REUSE_FROM; their flags are the same but for include paths and macros the headers do not
# read). GCC checks a precompiled header against each file's options and parses the headers
# themselves where it does not fit: the result is the same either way, only slower. Left out:
# the LibTorch trainer (its flags differ; a LibTorch header set takes 48 s to compile and saves
# 11 s a file), the CGAL and OpenMesh files, and clang (the sanitizer and fuzzer build: clang is
# stricter about a reused header's macros; per-target headers there, 357 s against 444 s for the
# sanitizer step's targets, are measured but not yet adopted).
set(WAYMARK_PCH_ACTIVE OFF)
if(WAYMARK_PCH AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set(WAYMARK_PCH_ACTIVE ON)
endif()

set(WAYMARK_PCH_HEADERS
  <algorithm> <array> <cmath> <cstddef> <cstdint> <filesystem> <fstream> <functional> <iostream>
  <map> <memory> <optional> <set> <sstream> <string> <unordered_map> <utility> <vector>
  <Eigen/Dense> <Eigen/Geometry> <nlohmann/json.hpp>)

# core/ is left out: its small files load the header slower than they parse what they need.
if(WAYMARK_PCH_ACTIVE)
  target_precompile_headers(waymark_motion PRIVATE ${WAYMARK_PCH_HEADERS})
  foreach(t waymark_scene waymark_planning waymark_collision waymark_diffusion waymark_pipeline waymark_cli)
    target_precompile_headers(${t} REUSE_FROM waymark_motion)
  endforeach()
  # diffusion/rng.cpp silences GCC 12's false "used uninitialized" in its AVX-512 intrinsics
  # around its own Eigen include (see the file); a precompiled Eigen would come in before that,
  # unsilenced, and fail the -Werror build for AVX-512 (scripts/check-isa.sh skylake-avx512).
  set_source_files_properties(diffusion/rng.cpp TARGET_DIRECTORY waymark_diffusion PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
endif()

# The test binaries (tests/CMakeLists.txt), called after they are defined.
function(waymark_precompile_tests)
  if(NOT WAYMARK_PCH_ACTIVE)
    return()
  endif()
  target_precompile_headers(test_scene PRIVATE ${WAYMARK_PCH_HEADERS} <gtest/gtest.h>)
  foreach(t test_planning test_pipeline test_motion test_collision test_core test_diffusion)
    target_precompile_headers(${t} REUSE_FROM test_scene)
  endforeach()
endfunction()
