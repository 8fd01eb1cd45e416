# A program outside the Waymark tree that uses the installed package: the test
# `InstalledPackage` installs the build into a temporary prefix, configures this folder with
# CMAKE_PREFIX_PATH pointing there, builds it and runs it.
cmake_minimum_required(VERSION 3.20)
project(waymark_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(Waymark 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE Waymark::waymark)
