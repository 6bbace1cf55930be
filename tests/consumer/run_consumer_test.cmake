# ctest driver: install the built library into WORK_DIR/prefix, then configure, build and run
# the consumer project against that prefix only.
foreach(var POSESERVO_BUILD_DIR CONSUMER_SOURCE_DIR WORK_DIR CMAKE_GENERATOR)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "run_consumer_test.cmake: ${var} is not set")
  endif()
endforeach()

function(run_step what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE result OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT result EQUAL 0)
    message(FATAL_ERROR "${what} failed (${result}):\n${out}\n${err}")
  endif()
  message(STATUS "${what}: ok\n${out}")
endfunction()

# docs/YOUR_ROBOT.md shows docs/examples/your_robot.cpp verbatim; the consumer build compiles it.
if(DEFINED YOUR_ROBOT_SOURCE)
  file(READ ${YOUR_ROBOT_SOURCE} program)
  file(READ ${YOUR_ROBOT_DOC} doc)
  string(FIND "${doc}" "${program}" found)
  if(found EQUAL -1)
    message(FATAL_ERROR "${YOUR_ROBOT_DOC} does not show ${YOUR_ROBOT_SOURCE} as it is: copy it in again")
  endif()
endif()

file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)
run_step("install" ${CMAKE_COMMAND} --install ${POSESERVO_BUILD_DIR} --prefix ${prefix})
run_step("configure consumer" ${CMAKE_COMMAND} -S ${CONSUMER_SOURCE_DIR} -B ${WORK_DIR}/build
  -G ${CMAKE_GENERATOR} -DCMAKE_BUILD_TYPE=${BUILD_TYPE} -DCMAKE_PREFIX_PATH=${prefix}
  -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF -DYOUR_ROBOT_SOURCE=${YOUR_ROBOT_SOURCE})
run_step("build consumer" ${CMAKE_COMMAND} --build ${WORK_DIR}/build)
run_step("run consumer" ${CMAKE_COMMAND} -E env POSESERVO_DATA_DIR=${prefix}/share/poseservo
  ${WORK_DIR}/build/consumer)
