find_package(benchmark REQUIRED)
get_filename_component(WAYMARK_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" ABSOLUTE)

foreach(b bench_scene bench_astar)
  add_executable(${b} ${b}.cpp)
  target_link_libraries(${b} PRIVATE waymark_planning waymark_scene benchmark::benchmark)
  target_compile_definitions(${b} PRIVATE WAYMARK_SOURCE_DIR="${PROJECT_SOURCE_DIR}" WAYMARK_SHARED_DIR="${WAYMARK_SHARED_DIR}")
  set_target_properties(${b} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endforeach()

add_executable(bench_collision bench_collision.cpp)
target_link_libraries(bench_collision PRIVATE waymark_collision waymark_collision_embree waymark_collision_cgal
  waymark_scene_cgal benchmark::benchmark)
set_target_properties(bench_collision PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(bench_generate bench_generate.cpp)
target_link_libraries(bench_generate PRIVATE waymark_pipeline benchmark::benchmark)
target_compile_definitions(bench_generate PRIVATE WAYMARK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(bench_generate PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

if(WAYMARK_TRAINING)
  add_executable(bench_engine bench_engine.cpp)
  target_link_libraries(bench_engine PRIVATE waymark_training waymark_diffusion benchmark::benchmark)
  set_target_properties(bench_engine PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endif()

# The contact cleanup applied to real takes (scripts/benchmark-cleanup.sh).
add_executable(cleanup_real cleanup_real.cpp)
target_link_libraries(cleanup_real PRIVATE waymark_motion)
set_target_properties(cleanup_real PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

# The infilling stage alone on real takes' conditions (where the raw feet slide).
add_executable(infill_real infill_real.cpp)
target_link_libraries(infill_real PRIVATE waymark_pipeline)
set_target_properties(infill_real PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
