# The installed-package test (ctest InstalledPackage): cmake --install into a fresh prefix,
# build tests/consumer against it with find_package(Waymark), run it, and run the installed
# CLI, which must find the installed models on its own.
#   cmake -DBUILD_DIR=... -DSOURCE_DIR=... -DWORK_DIR=... -DCXX=... -P run_consumer_test.cmake
function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err WORKING_DIRECTORY ${WORK_DIR})
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})
run("cmake --install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${WORK_DIR}/prefix)
foreach(f lib/libwaymark.so lib/cmake/Waymark/WaymarkConfig.cmake include/waymark/pipeline/generate.h
    bin/waymark share/waymark/models/trajectory.safetensors)
  if(NOT EXISTS ${WORK_DIR}/prefix/${f})
    message(FATAL_ERROR "the install has no ${f}")
  endif()
endforeach()
run("configuring the consumer" ${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/consumer -B ${WORK_DIR}/build
  -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix -DCMAKE_CXX_COMPILER=${CXX} -DCMAKE_BUILD_TYPE=Release)
run("building the consumer" ${CMAKE_COMMAND} --build ${WORK_DIR}/build)
run("running the consumer" ${WORK_DIR}/build/consumer ${SOURCE_DIR}/examples/armchair/scene.json
  ${WORK_DIR}/prefix/share/waymark/models ${WORK_DIR}/out.bvh)
if(NOT last_output MATCHES "\"frames\":[1-9][0-9]*" OR NOT last_output MATCHES "\"legs\":2")
  message(FATAL_ERROR "unexpected consumer output: ${last_output}")
endif()
file(READ ${WORK_DIR}/out.bvh bvh LIMIT 64)
if(NOT bvh MATCHES "^HIERARCHY")
  message(FATAL_ERROR "the consumer's BVH does not start with HIERARCHY: [${bvh}]")
endif()
# The installed CLI, run from a folder without models/: it uses PREFIX/share/waymark/models.
run("the installed CLI" ${WORK_DIR}/prefix/bin/waymark -q generate ${SOURCE_DIR}/examples/armchair/scene.json
  -o ${WORK_DIR}/cli --steps 2)
if(NOT EXISTS ${WORK_DIR}/cli/sample_000.bvh)
  message(FATAL_ERROR "the installed CLI wrote no sample_000.bvh")
endif()
file(REMOVE_RECURSE ${WORK_DIR})
message(STATUS "installed package: consumer built and ran: ${last_output}")
