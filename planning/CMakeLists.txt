add_library(waymark_planning STATIC
  astar.cpp
  milestones.cpp
  movingai.cpp
  route.cpp
  smoothing.cpp)
target_link_libraries(waymark_planning PUBLIC waymark_scene waymark_core waymark_flags)
