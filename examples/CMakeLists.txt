add_executable(waymark-make-furniture make_furniture.cpp)
target_link_libraries(waymark-make-furniture PRIVATE waymark_flags)
set_target_properties(waymark-make-furniture PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
