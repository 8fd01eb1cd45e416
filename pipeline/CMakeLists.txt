add_library(waymark_pipeline STATIC
  dataset_builder.cpp
  evaluation.cpp
  generate.cpp
  stages/assembly.cpp
  stages/goal_pose.cpp
  stages/legs.cpp
  stages/milestone_points.cpp
  stages/milestone_poses.cpp
  stages/motion_infilling.cpp
  stages/sampling.cpp
  stages/trajectory_completion.cpp
  plan_output.cpp
  reports.cpp
  view.cpp
  viewer_assets.cpp)
# The viewer's page script: three.js and viewer/src/viewer.js bundled by esbuild (both from
# the npm registry, versions pinned in viewer/package-lock.json) and embedded in the binary.
if(WAYMARK_VIEWER)
  find_program(WAYMARK_NPM npm)
  if(NOT WAYMARK_NPM)
    message(FATAL_ERROR "npm not found: install Debian's npm (scripts/install-deps.sh does) or configure with -DWAYMARK_VIEWER=OFF")
  endif()
  set(viewer_dir ${PROJECT_SOURCE_DIR}/viewer)
  set(viewer_js ${CMAKE_BINARY_DIR}/viewer/viewer.js)
  add_custom_command(OUTPUT ${viewer_dir}/node_modules/.package-lock.json
    COMMAND ${WAYMARK_NPM} ci --no-audit --no-fund --loglevel=error
    DEPENDS ${viewer_dir}/package.json ${viewer_dir}/package-lock.json
    WORKING_DIRECTORY ${viewer_dir}
    COMMENT "Installing the viewer's npm packages (three, esbuild)")
  add_custom_command(OUTPUT ${viewer_js}
    COMMAND ${viewer_dir}/node_modules/.bin/esbuild src/viewer.js --bundle --minify --format=iife --target=es2020
      --legal-comments=none --log-level=warning --outfile=${viewer_js}
    DEPENDS ${viewer_dir}/src/viewer.js ${viewer_dir}/node_modules/.package-lock.json
    WORKING_DIRECTORY ${viewer_dir}
    COMMENT "Bundling the viewer script")
  add_custom_target(waymark_viewer_js DEPENDS ${viewer_js})
  add_dependencies(waymark_pipeline waymark_viewer_js)
  set_source_files_properties(viewer_assets.cpp PROPERTIES
    OBJECT_DEPENDS "${viewer_js};${viewer_dir}/src/index.html"
    COMPILE_DEFINITIONS "WAYMARK_VIEWER_JS=\"${viewer_js}\";WAYMARK_VIEWER_HTML=\"${viewer_dir}/src/index.html\"")
endif()
target_link_libraries(waymark_pipeline PUBLIC waymark_diffusion waymark_collision waymark_planning waymark_motion waymark_scene waymark_core waymark_flags
  nlohmann_json::nlohmann_json)

# The command line, one file per command (CLI11 is header-only and costly to compile, so it
# stays out of the libraries that scripts/check-isa.sh compiles for other instruction sets).
add_library(waymark_cli STATIC
  cli/check.cpp
  cli/cli.cpp
  cli/dataset.cpp
  cli/eval.cpp
  cli/generate.cpp
  cli/inspect.cpp
  cli/plan.cpp
  cli/train.cpp
  cli/view.cpp)
target_compile_definitions(waymark_cli PRIVATE WAYMARK_DEFAULT_MODELS="${PROJECT_SOURCE_DIR}/models")
target_link_libraries(waymark_cli PUBLIC waymark_pipeline waymark_flags CLI11::CLI11)

add_executable(waymark main.cpp)
target_link_libraries(waymark PRIVATE waymark_cli)
set_target_properties(waymark PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
# One translation unit for the commands: CLI11 2.1 (Debian's) emits ~200 functions (its
# formatter, config parser, validators) into every file that includes it, ~5 s of -O3 code
# generation each, nine times over.
set_target_properties(waymark_cli PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
