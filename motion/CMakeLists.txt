add_library(waymark_motion STATIC
  bvh.cpp
  character.cpp
  fbx.cpp
  gltf.cpp
  dataset.cpp
  foot_contact.cpp
  metrics.cpp
  representation.cpp
  stage_layout.cpp
  tree_motion.cpp
  rotation.cpp
  skeleton.cpp
  skeleton_mapping.cpp)
target_link_libraries(waymark_motion PUBLIC waymark_core waymark_flags PRIVATE nlohmann_json::nlohmann_json TinyGLTF::TinyGLTF assimp::assimp)
