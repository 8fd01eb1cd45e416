cmake_minimum_required(VERSION 3.20)
project(waymark VERSION 0.1.0 LANGUAGES CXX)

# C++17; a trainer-only build may ask for a later one (-DCMAKE_CXX_STANDARD=20) for a newer LibTorch.
if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Every module is also linked into the shared library libwaymark (find_package(Waymark)).
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(WAYMARK_NATIVE "Compile for the building machine's CPU (-march=native)" ON)
# An explicit instruction set instead (e.g. haswell, skylake-avx512, x86-64); overrides
# WAYMARK_NATIVE. CI compiles the libraries with haswell and skylake-avx512 this way.
set(WAYMARK_ARCH "" CACHE STRING "-march value instead of native (empty: native when WAYMARK_NATIVE)")
option(WAYMARK_WERROR "Treat compiler warnings as errors" OFF)
option(WAYMARK_BUILD_TESTS "Build the GoogleTest suites" ON)
option(WAYMARK_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(WAYMARK_TRAINING "Build the LibTorch trainer (needs libtorch-dev)" OFF)
option(WAYMARK_VIEWER "Embed the HTML viewer of 'waymark view' (needs npm at build time)" ON)
option(WAYMARK_SANITIZE "Build everything with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(WAYMARK_FUZZ "Build the libFuzzer targets of fuzz/ (clang; implies the sanitizers)" OFF)
option(WAYMARK_PCH "Precompile the headers most files include (the standard library, Eigen, nlohmann-json; GoogleTest for the tests): GCC only" ON)
option(WAYMARK_TRAINER_ONLY "Build only the stand-alone trainer waymark-train (LibTorch, Eigen, CLI11, nlohmann-json; scripts/train-device.sh)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(WAYMARK_OPT "-O3" CACHE STRING "Optimization flag of Release builds (the trainer self-test builds at -O1)")
set(CMAKE_CXX_FLAGS_RELEASE "${WAYMARK_OPT} -DNDEBUG")

if(WAYMARK_ARCH)
  set(WAYMARK_MARCH_FLAG -march=${WAYMARK_ARCH})
elseif(WAYMARK_NATIVE)
  set(WAYMARK_MARCH_FLAG -march=native)
endif()

if(WAYMARK_TRAINER_ONLY)
  include(cmake/trainer_only.cmake)
  return()
endif()

if(WAYMARK_SANITIZE OR WAYMARK_FUZZ)
  # Any report is fatal, so a sanitizer finding fails the test or the fuzz run.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(WAYMARK_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(assimp REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(CGAL REQUIRED)
# OpenMesh's own package (CGAL's FindOpenMesh module would shadow it).
find_package(OpenMesh REQUIRED CONFIG)
if(WAYMARK_TRAINING)
  # Imported targets are directory-scoped: found here so tests/ sees them too.
  find_package(Torch REQUIRED)
endif()

# Flags shared by every Waymark target.
add_library(waymark_flags INTERFACE)
target_compile_options(waymark_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter
  # GCC 12 reports false "maybe-uninitialized" positives inside its AVX-512 intrinsics
  # headers (the _mm512_undefined_* of avx512fintrin.h, GCC bug 105593) when Eigen is
  # inlined with -march=native; scripts/check-isa.sh proves the rest clean per ISA.
  $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
if(WAYMARK_WERROR)
  target_compile_options(waymark_flags INTERFACE -Werror)
endif()
if(WAYMARK_MARCH_FLAG)
  target_compile_options(waymark_flags INTERFACE ${WAYMARK_MARCH_FLAG})
endif()
target_include_directories(waymark_flags INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(waymark_flags INTERFACE Eigen3::Eigen Threads::Threads)

add_subdirectory(core)
add_subdirectory(scene)
add_subdirectory(planning)
add_subdirectory(motion)
add_subdirectory(collision)
add_subdirectory(diffusion)
if(WAYMARK_TRAINING)
  add_subdirectory(training)
endif()
add_subdirectory(pipeline)
if(WAYMARK_TRAINING)
  add_dependencies(waymark waymark-train)  # `waymark train` runs it (pipeline/cli/train.cpp)
endif()
add_subdirectory(examples)
if(WAYMARK_FUZZ)
  add_subdirectory(fuzz)
endif()

include(cmake/precompiled_headers.cmake)
include(cmake/install.cmake)

if(WAYMARK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  waymark_precompile_tests()
endif()
if(WAYMARK_BUILD_BENCH)
  add_subdirectory(bench)
endif()
