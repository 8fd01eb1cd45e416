add_library(waymark_core STATIC
  atomic_file.cpp
  parallel.cpp
  timing.cpp)
target_link_libraries(waymark_core PUBLIC waymark_flags)
