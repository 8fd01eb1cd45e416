# libFuzzer targets (clang only): configure a separate build with
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -DWAYMARK_FUZZ=ON -DWAYMARK_BUILD_TESTS=OFF -DWAYMARK_BUILD_BENCH=OFF
# and run scripts/fuzz.sh. Every target accepts only waymark::Error from the code under
# test: any other exception, a crash, a leak or undefined behaviour is a finding.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "WAYMARK_FUZZ needs clang (libFuzzer): CC=clang CXX=clang++")
endif()

function(waymark_fuzzer name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE ${WAYMARK_FUZZ_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()

set(WAYMARK_FUZZ_LIBS waymark_scene waymark_motion waymark_core)
waymark_fuzzer(fuzz_scene_file fuzz_scene_file.cpp)
waymark_fuzzer(fuzz_bvh fuzz_bvh.cpp)
waymark_fuzzer(fuzz_mesh fuzz_mesh.cpp)
waymark_fuzzer(fuzz_safetensors fuzz_safetensors.cpp)
waymark_fuzzer(fuzz_assimp fuzz_assimp.cpp)
add_custom_target(fuzzers DEPENDS fuzz_scene_file fuzz_bvh fuzz_mesh fuzz_safetensors fuzz_assimp)
