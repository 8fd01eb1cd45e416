# The inference engine: Eigen only (no LibTorch at run time).
add_library(waymark_diffusion STATIC
  layers.cpp
  model.cpp
  model_io.cpp
  vq.cpp
  codes.cpp
  rng.cpp
  schedule.cpp)
target_link_libraries(waymark_diffusion PUBLIC waymark_core waymark_flags PRIVATE nlohmann_json::nlohmann_json)
