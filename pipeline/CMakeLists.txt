add_library(waymark_pipeline STATIC
  commands.cpp
  dataset_builder.cpp
  evaluation.cpp
  generate.cpp
  plan_output.cpp)
target_compile_definitions(waymark_pipeline PRIVATE WAYMARK_DEFAULT_MODELS="${PROJECT_SOURCE_DIR}/models")
if(WAYMARK_TRAINING)
  target_link_libraries(waymark_pipeline PUBLIC waymark_training)
else()
  target_sources(waymark_pipeline PRIVATE train_unavailable.cpp)
endif()
target_link_libraries(waymark_pipeline PUBLIC waymark_diffusion waymark_collision waymark_planning waymark_motion waymark_scene waymark_core waymark_flags
  nlohmann_json::nlohmann_json CLI11::CLI11)

add_executable(waymark main.cpp)
target_link_libraries(waymark PRIVATE waymark_pipeline)
set_target_properties(waymark PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
