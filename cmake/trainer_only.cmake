# The trainer-only configuration (-DWAYMARK_TRAINER_ONLY=ON): `waymark-train` and what it
# needs — core, diffusion, the motion layout, training — against any LibTorch, CPU or CUDA.
# For a machine that has LibTorch but none of Waymark's other dependencies (the GPU machine of
# scripts/train-device.sh): Eigen, CLI11 and nlohmann-json may come as headers in
# WAYMARK_VENDOR_DIR/include, and LibTorch as a Python torch package (WAYMARK_TORCH_DIR, used
# when find_package(Torch) fails).
set(WAYMARK_VENDOR_DIR "" CACHE PATH "Folder whose include/ holds Eigen, CLI11 and nlohmann-json headers")
set(WAYMARK_TORCH_DIR "" CACHE PATH "A torch package folder (include/, lib/) when find_package(Torch) fails")

find_package(Threads REQUIRED)

# A header-only dependency: its package if installed, else an imported target on the vendored
# headers (HEADER is a file that must be under the include folder).
function(waymark_header_target target package header)
  if(TARGET ${target})
    return()
  endif()
  find_package(${package} QUIET CONFIG)
  if(TARGET ${target})
    return()
  endif()
  find_path(_dir ${header} PATHS ${WAYMARK_VENDOR_DIR}/include ${WAYMARK_VENDOR_DIR}/include/eigen3
                                 /usr/include/eigen3 /usr/local/include/eigen3 NO_CACHE)
  if(NOT _dir)
    message(FATAL_ERROR "trainer-only build: ${header} not found (install ${package} or pass "
                        "-DWAYMARK_VENDOR_DIR=DIR with DIR/include/${header})")
  endif()
  add_library(${target} INTERFACE IMPORTED GLOBAL)
  set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES ${_dir})
  message(STATUS "trainer-only build: ${package} headers from ${_dir}")
endfunction()
waymark_header_target(Eigen3::Eigen Eigen3 Eigen/Core)
waymark_header_target(nlohmann_json::nlohmann_json nlohmann_json nlohmann/json.hpp)
waymark_header_target(CLI11::CLI11 CLI11 CLI/CLI.hpp)

option(WAYMARK_TORCH_MANUAL "Use WAYMARK_TORCH_DIR's headers and libraries without find_package(Torch)" OFF)
if(NOT WAYMARK_TORCH_MANUAL)
  find_package(Torch QUIET)
endif()
if(NOT Torch_FOUND)
  if(NOT WAYMARK_TORCH_DIR)
    message(FATAL_ERROR "trainer-only build: LibTorch not found (pass -DCMAKE_PREFIX_PATH=<torch cmake prefix> or "
                        "-DWAYMARK_TORCH_DIR=<torch package folder>)")
  endif()
  # The package's own layout: headers in include/ and include/torch/csrc/api/include, shared
  # libraries in lib/. libtorch_cuda is linked even though nothing names it, else the CUDA
  # backend is not registered and no GPU is seen.
  set(TORCH_INCLUDE_DIRS ${WAYMARK_TORCH_DIR}/include ${WAYMARK_TORCH_DIR}/include/torch/csrc/api/include)
  set(TORCH_LIBRARIES "")
  foreach(lib torch torch_cpu c10)
    find_library(_lib_${lib} ${lib} PATHS ${WAYMARK_TORCH_DIR}/lib NO_DEFAULT_PATH REQUIRED)
    list(APPEND TORCH_LIBRARIES ${_lib_${lib}})
  endforeach()
  foreach(lib torch_cuda c10_cuda)
    find_library(_lib_${lib} ${lib} PATHS ${WAYMARK_TORCH_DIR}/lib NO_DEFAULT_PATH)
    if(_lib_${lib})
      list(APPEND TORCH_LIBRARIES "-Wl,--no-as-needed" ${_lib_${lib}} "-Wl,--as-needed")
    endif()
  endforeach()
  set(WAYMARK_TORCH_CXX11_ABI "1" CACHE STRING "_GLIBCXX_USE_CXX11_ABI of the torch package (torch._C._GLIBCXX_USE_CXX11_ABI)")
  add_compile_definitions(_GLIBCXX_USE_CXX11_ABI=${WAYMARK_TORCH_CXX11_ABI})
  message(STATUS "trainer-only build: LibTorch from ${WAYMARK_TORCH_DIR} (${TORCH_LIBRARIES})")
else()
  message(STATUS "trainer-only build: LibTorch ${Torch_VERSION} (${TORCH_LIBRARIES})")
endif()

add_library(waymark_flags INTERFACE)
target_compile_options(waymark_flags INTERFACE -Wall -Wextra -Wno-unused-parameter
  $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized> ${WAYMARK_MARCH_FLAG})
if(WAYMARK_WERROR)
  target_compile_options(waymark_flags INTERFACE -Werror)
endif()
target_include_directories(waymark_flags INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(waymark_flags INTERFACE Eigen3::Eigen Threads::Threads)

add_subdirectory(core)
add_subdirectory(diffusion)
# The part of motion/ the trainer uses: the stage layout and the representation under it.
add_library(waymark_motion STATIC motion/stage_layout.cpp motion/representation.cpp motion/rotation.cpp
                                  motion/skeleton.cpp)
target_link_libraries(waymark_motion PUBLIC waymark_core waymark_flags PRIVATE nlohmann_json::nlohmann_json)
add_subdirectory(training)
add_executable(waymark-train training/train_main.cpp)
target_link_libraries(waymark-train PRIVATE waymark_training CLI11::CLI11 nlohmann_json::nlohmann_json)
set_target_properties(waymark-train PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
