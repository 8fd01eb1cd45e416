# The inference engine: Eigen only (no LibTorch at run time).
add_library(waymark_diffusion STATIC
  layers.cpp
  rng.cpp
  schedule.cpp)
target_link_libraries(waymark_diffusion PUBLIC waymark_core waymark_flags)
