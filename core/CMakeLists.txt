add_library(waymark_core STATIC
  atomic_file.cpp
  contained.cpp
  hash.cpp
  packed_columns.cpp
  parallel.cpp
  safetensors.cpp
  timing.cpp)
target_link_libraries(waymark_core PUBLIC waymark_flags PRIVATE nlohmann_json::nlohmann_json)
