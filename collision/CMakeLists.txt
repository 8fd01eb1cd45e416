find_package(embree 3 REQUIRED)
add_library(waymark_collision STATIC
  body.cpp
  penetration.cpp)
target_link_libraries(waymark_collision PUBLIC waymark_motion waymark_scene waymark_core waymark_flags
  PRIVATE waymark_collision_tetgen waymark_collision_embree waymark_collision_cgal)

# Plain geometry shared by the library and the CGAL unit.
add_library(waymark_collision_geometry STATIC pseudo_normal.cpp)
target_link_libraries(waymark_collision_geometry PUBLIC waymark_flags)

# Heavy or C-style dependencies, each in its own translation unit.
add_library(waymark_collision_tetgen STATIC tetra.cpp)
target_link_libraries(waymark_collision_tetgen PUBLIC waymark_flags PRIVATE tet)
target_compile_options(waymark_collision_tetgen PRIVATE -Wno-shadow -Wno-pedantic)
add_library(waymark_collision_embree STATIC embree_index.cpp)
target_link_libraries(waymark_collision_embree PUBLIC waymark_flags PRIVATE embree)
add_library(waymark_collision_cgal STATIC cgal_index.cpp)
target_link_libraries(waymark_collision_cgal PUBLIC waymark_flags waymark_collision_geometry PRIVATE CGAL::CGAL)
