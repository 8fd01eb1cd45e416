# Precompiled headers (WAYMARK_PCH): every file parses the standard library, Eigen and
# nlohmann-json again (GoogleTest too in the tests), 2-4 s of a 5-20 s compile at -O3
# (motion/ and diffusion/: 181 → 155 s on one core; a test file 12.3 → 9.2 s).
# GCC (the main build): the set is compiled once for the libraries and once for the tests,
# and the other targets reuse it (REUSE_FROM; their flags are the same but for include paths
# and macros the headers do not read). GCC checks a precompiled header against each file's
# options and parses the headers themselves where it does not fit: the result is the same
# either way, only slower. Clang (the sanitizer and fuzzer build): one header per target
# (REUSE_FROM under clang not tried): the sanitizer step's targets in 357 s against 444 s
# without in an A/B beside nothing else (fresh build folders, two jobs, 2-core AMD EPYC), but
# in fresh-clone CI runs that build took about 426 s with them against about 440 s before, so
# the gain there is small. Left out: the LibTorch trainer
# (its flags differ; a LibTorch header set takes 48 s to compile and saves 11 s a file), the
# CGAL and OpenMesh files, and other compilers.
set(WAYMARK_PCH_ACTIVE OFF)
set(WAYMARK_PCH_SHARED OFF)
if(WAYMARK_PCH AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set(WAYMARK_PCH_ACTIVE ON)
  set(WAYMARK_PCH_SHARED ON)
elseif(WAYMARK_PCH AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  set(WAYMARK_PCH_ACTIVE ON)
endif()

# Precompile `headers` for `owner` and give them to `others`: reused (GCC) or each its own.
function(waymark_precompile owner others)
  target_precompile_headers(${owner} PRIVATE ${ARGN})
  foreach(t ${others})
    if(WAYMARK_PCH_SHARED)
      target_precompile_headers(${t} REUSE_FROM ${owner})
    else()
      target_precompile_headers(${t} PRIVATE ${ARGN})
    endif()
  endforeach()
endfunction()

set(WAYMARK_PCH_HEADERS
  <algorithm> <array> <cmath> <cstddef> <cstdint> <filesystem> <fstream> <functional> <iostream>
  <map> <memory> <optional> <set> <sstream> <string> <unordered_map> <utility> <vector>
  <Eigen/Dense> <Eigen/Geometry> <nlohmann/json.hpp>)

# core/ is left out: its small files load the header slower than they parse what they need.
if(WAYMARK_PCH_ACTIVE)
  waymark_precompile(waymark_motion
    "waymark_scene;waymark_planning;waymark_collision;waymark_diffusion;waymark_pipeline;waymark_cli"
    ${WAYMARK_PCH_HEADERS})
  # Files that include core/quiet_intrinsics.h before Eigen (GCC 12's false AVX-512 "used
  # uninitialized", see there): a precompiled Eigen would come in first — GCC does not keep a
  # diagnostic pragma's state in a precompiled header — and fail the -Werror build for AVX-512.
  set_source_files_properties(diffusion/rng.cpp TARGET_DIRECTORY waymark_diffusion PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
endif()

# The test binaries (tests/CMakeLists.txt), called after they are defined.
function(waymark_precompile_tests)
  if(NOT WAYMARK_PCH_ACTIVE)
    return()
  endif()
  waymark_precompile(test_scene
    "test_planning;test_pipeline;test_motion;test_collision;test_core;test_diffusion"
    ${WAYMARK_PCH_HEADERS} <gtest/gtest.h>)
  set_source_files_properties(${PROJECT_SOURCE_DIR}/tests/motion/metrics_test.cpp TARGET_DIRECTORY test_motion PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
endfunction()
