find_package(GTest REQUIRED)
set(WAYMARK_TEST_OPT "-O1" CACHE STRING "Optimization flag of the test binaries' own code in Release builds (empty: the build's)")
include(GoogleTest)

# ../shared beside the repository holds the real data; tests that need it skip without it.
get_filename_component(WAYMARK_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" ABSOLUTE)

function(waymark_test name)
  add_executable(${name} ${ARGN})
  # Each binary links the libraries it tests (below), not the whole pipeline: the sanitizer
  # build of the libraries' tests (scripts/sanitize.sh --libraries) then compiles no pipeline,
  # command line or viewer.
  target_link_libraries(${name} PRIVATE waymark_motion GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json
    assimp::assimp)
  target_compile_definitions(${name} PRIVATE
    WAYMARK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    WAYMARK_SHARED_DIR="${WAYMARK_SHARED_DIR}"
    WAYMARK_BINARY="$<TARGET_FILE:waymark>"
    WAYMARK_FURNITURE_BINARY="$<TARGET_FILE:waymark-make-furniture>")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # The tests' own code at -O1 (WAYMARK_TEST_OPT): it calls the libraries, which keep -O3, and
  # the command line, and compiles in less time.
  if(WAYMARK_TEST_OPT AND CMAKE_BUILD_TYPE STREQUAL "Release")
    target_compile_options(${name} PRIVATE ${WAYMARK_TEST_OPT})
  endif()
  # Each test carries its binary as label (ctest -L test_scene), for scripts/sanitize.sh --libraries.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS ${name})
endfunction()

waymark_test(test_scene
  scene/scene_file_test.cpp
  scene/mesh_test.cpp
  scene/mesh_readers_test.cpp
  scene/voxelize_test.cpp
  scene/walkable_map_test.cpp
  scene/anchors_test.cpp
  scene/features_test.cpp
  scene/mesh_layer_test.cpp)
target_link_libraries(test_scene PRIVATE waymark_scene)
waymark_test(test_planning
  planning/astar_test.cpp
  planning/smoothing_test.cpp
  planning/milestones_test.cpp
  planning/route_test.cpp)
target_link_libraries(test_planning PRIVATE waymark_planning)
waymark_test(test_pipeline
  pipeline/cli_test.cpp
  pipeline/generate_test.cpp
  pipeline/bad_inputs_test.cpp
  pipeline/determinism_test.cpp)
target_link_libraries(test_pipeline PRIVATE waymark_pipeline)
if(WAYMARK_VIEWER)
  find_package(PNG REQUIRED)
  target_sources(test_pipeline PRIVATE pipeline/view_test.cpp)
  target_link_libraries(test_pipeline PRIVATE PNG::PNG)
endif()
add_dependencies(test_pipeline waymark waymark-make-furniture)
waymark_test(test_motion
  motion/bvh_test.cpp
  motion/fbx_test.cpp
  motion/foot_contact_test.cpp
  motion/gltf_test.cpp
  motion/metrics_test.cpp
  motion/representation_test.cpp
  motion/skeleton_mapping_test.cpp)
target_link_libraries(test_motion PRIVATE TinyGLTF::TinyGLTF)
waymark_test(test_collision
  collision/penetration_test.cpp)
target_link_libraries(test_collision PRIVATE waymark_collision waymark_planning waymark_collision_embree waymark_collision_cgal waymark_collision_geometry)
waymark_test(test_core
  core/packed_columns_test.cpp
  core/parallel_test.cpp)
target_link_libraries(test_core PRIVATE waymark_core)
waymark_test(test_diffusion
  diffusion/layers_test.cpp
  diffusion/model_test.cpp
  diffusion/schedule_test.cpp
  diffusion/vq_test.cpp)
target_link_libraries(test_diffusion PRIVATE waymark_diffusion)
if(WAYMARK_TRAINING)
  waymark_test(test_training training/parity_test.cpp training/stage_parity_test.cpp training/trainer_test.cpp)
  target_link_libraries(test_training PRIVATE waymark_training waymark_diffusion waymark_pipeline)
  target_compile_definitions(test_training PRIVATE WAYMARK_TRAIN_BINARY="$<TARGET_FILE:waymark-train>")
  add_dependencies(test_training waymark waymark-train)
endif()

# The installed package, used from a project outside this tree (tests/consumer).
add_test(NAME InstalledPackage.ConsumerBuildsAndRunsAgainstTheInstall
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DWORK_DIR=${CMAKE_BINARY_DIR}/consumer-test -DCXX=${CMAKE_CXX_COMPILER}
    -P ${PROJECT_SOURCE_DIR}/tests/consumer/run_consumer_test.cmake)
set_tests_properties(InstalledPackage.ConsumerBuildsAndRunsAgainstTheInstall PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
