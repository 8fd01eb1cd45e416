# `cmake --install BUILD --prefix PREFIX` installs the CLI (bin/waymark), the shipped models
# (share/waymark/models), the public headers (include/waymark/...) and libwaymark.so with
# the CMake package Waymark: find_package(Waymark) gives the target Waymark::waymark.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(waymark_modules waymark_cli waymark_pipeline waymark_diffusion waymark_collision waymark_collision_tetgen
  waymark_collision_embree waymark_collision_cgal waymark_collision_geometry waymark_planning
  waymark_motion waymark_scene waymark_scene_cgal waymark_scene_openmesh waymark_core)

# One shared library holding every module: their object files are its sources; linking the
# modules themselves as well brings in their third-party libraries (privately; the archive
# members are already defined by the objects, so nothing is linked twice).
set(waymark_objects)
foreach(m ${waymark_modules})
  list(APPEND waymark_objects $<TARGET_OBJECTS:${m}>)
endforeach()
add_library(waymark_library SHARED cmake/library.cpp ${waymark_objects})
target_link_libraries(waymark_library
  PRIVATE ${waymark_modules}
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
# Eigen's fixed-size types cross the API: consumers must compile for the same instruction
# set (with WAYMARK_NATIVE, the same -march=native; see docs/user-guide.md, "As a library").
if(WAYMARK_MARCH_FLAG)
  target_compile_options(waymark_library INTERFACE ${WAYMARK_MARCH_FLAG})
endif()
# A sanitizer build's library needs the sanitizer runtime in the programs that use it.
if(WAYMARK_SANITIZE OR WAYMARK_FUZZ)
  target_link_options(waymark_library INTERFACE -fsanitize=address,undefined)
endif()
target_include_directories(waymark_library INTERFACE
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/waymark> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(waymark_library PROPERTIES OUTPUT_NAME waymark EXPORT_NAME waymark
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})

install(TARGETS waymark RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# `waymark train` runs the trainer installed beside it (LibTorch stays out of `waymark`).
if(WAYMARK_TRAINING)
  install(TARGETS waymark-train RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(TARGETS waymark_library EXPORT WaymarkTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
foreach(dir core scene planning motion collision diffusion pipeline)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${dir} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/waymark
    FILES_MATCHING PATTERN "*.h")
endforeach()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/waymark/models
  FILES_MATCHING PATTERN "*.safetensors" PATTERN "*.md" PATTERN "*.ckpt" EXCLUDE
  PATTERN "candidates" EXCLUDE)  # models the benchmark has not judged better (models/README.md)
install(EXPORT WaymarkTargets NAMESPACE Waymark:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/Waymark)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/WaymarkConfig.cmake.in
  ${CMAKE_BINARY_DIR}/WaymarkConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/Waymark)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/WaymarkConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/WaymarkConfig.cmake ${CMAKE_BINARY_DIR}/WaymarkConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/Waymark)
