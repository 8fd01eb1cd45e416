add_library(waymark_motion STATIC
  bvh.cpp
  rotation.cpp
  skeleton.cpp)
target_link_libraries(waymark_motion PUBLIC waymark_core waymark_flags)
