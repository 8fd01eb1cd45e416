add_library(waymark_scene STATIC
  anchors.cpp
  features.cpp
  mesh.cpp
  mesh_io.cpp
  mesh_readers.cpp
  scene.cpp
  scene_file.cpp
  voxelize.cpp
  walkable_map.cpp)
target_link_libraries(waymark_scene PUBLIC waymark_core waymark_flags
  PRIVATE assimp::assimp nlohmann_json::nlohmann_json waymark_scene_cgal)

# CGAL's templates are heavy: they live in this one translation unit.
add_library(waymark_scene_cgal STATIC mesh_checks.cpp)
target_link_libraries(waymark_scene_cgal PUBLIC waymark_flags PRIVATE CGAL::CGAL)

# OpenMesh (the halfedge layer: display simplification, normals) in this one translation unit.
add_library(waymark_scene_openmesh STATIC mesh_layer.cpp)
target_link_libraries(waymark_scene_openmesh PUBLIC waymark_flags PRIVATE OpenMeshCore OpenMeshTools)
target_link_libraries(waymark_scene PUBLIC waymark_scene_openmesh)

