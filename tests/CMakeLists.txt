find_package(GTest REQUIRED)
include(GoogleTest)

# Shared main and helpers; precompiled headers keep Eigen + gtest parsing to once per build.
add_library(poseservo_test_support STATIC support/test_main.cpp)
target_link_libraries(poseservo_test_support PUBLIC poseservo::poseservo GTest::gtest poseservo_warnings)
target_include_directories(poseservo_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(poseservo_test_support PUBLIC POSESERVO_TEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_precompile_headers(poseservo_test_support PUBLIC
  <Eigen/Core> <Eigen/Geometry> <gtest/gtest.h> <vector> <string> <thread> <atomic>)
if(POSESERVO_SANITIZE)
  # Sanitizers slow the hammer tests ~10x: they run fewer (still a million) operations.
  target_compile_definitions(poseservo_test_support PUBLIC POSESERVO_UNDER_SANITIZER=1)
endif()

# poseservo_add_test(NAME SOURCES... [LABELS l...] [LIBS l...])
function(poseservo_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LABELS;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE poseservo_test_support ${ARG_LIBS})
  target_precompile_headers(${name} REUSE_FROM poseservo_test_support)
  # One label per test: gtest_discover_tests (CMake 3.25) writes PROPERTIES unquoted, so a second
  # label would arrive as a stray property name and be lost.
  list(LENGTH ARG_LABELS label_count)
  if(label_count GREATER 1)
    message(FATAL_ERROR "poseservo_add_test(${name}): one label only, got '${ARG_LABELS}'")
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${ARG_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()

poseservo_add_test(test_so3 SOURCES core/test_so3.cpp LABELS core)
poseservo_add_test(test_se3 SOURCES core/test_se3.cpp LABELS core)
poseservo_add_test(test_small_spd SOURCES core/test_small_spd.cpp LABELS core)
poseservo_add_test(test_sincos SOURCES core/test_sincos.cpp LABELS core)
poseservo_add_test(test_fork_join SOURCES core/test_fork_join.cpp LABELS concurrency)
poseservo_add_test(test_thread_scheduling SOURCES core/test_thread_scheduling.cpp LABELS core)
poseservo_add_test(test_config SOURCES core/test_config.cpp LABELS core)
poseservo_add_test(test_atomic_file SOURCES core/test_atomic_file.cpp LABELS core)
poseservo_add_test(test_error_log SOURCES core/test_error_log.cpp LABELS concurrency)
poseservo_add_test(test_ring_buffer SOURCES core/test_ring_buffer.cpp LABELS concurrency)
poseservo_add_test(test_latest_value SOURCES core/test_latest_value.cpp LABELS concurrency)
poseservo_add_test(test_clock SOURCES core/test_clock.cpp LABELS concurrency)

poseservo_add_test(test_robot_model SOURCES robot/test_robot_model.cpp LABELS robot)
poseservo_add_test(test_kinematics SOURCES robot/test_kinematics.cpp LABELS robot)
poseservo_add_test(test_dynamics SOURCES robot/test_dynamics.cpp LABELS robot)
poseservo_add_test(test_derivatives SOURCES robot/test_derivatives.cpp LABELS robot)
if(POSESERVO_HAVE_MUJOCO)
  poseservo_add_test(test_mujoco_dynamics SOURCES robot/test_mujoco_dynamics.cpp LABELS robot LIBS poseservo_mujoco)
  poseservo_add_test(test_mujoco_panda SOURCES sim/test_mujoco_panda.cpp LABELS sim LIBS poseservo_mujoco)
  if(POSESERVO_HAVE_MUJOCO_RENDERING)
    poseservo_add_test(test_mujoco_camera SOURCES sim/test_mujoco_camera.cpp LABELS sim)
  endif()
endif()

poseservo_add_test(test_costs_actions SOURCES control/test_costs_actions.cpp LABELS control)
poseservo_add_test(test_fddp SOURCES control/test_fddp.cpp LABELS control)
poseservo_add_test(test_pose_integrator SOURCES control/test_pose_integrator.cpp LABELS control)
poseservo_add_test(test_servo_reference SOURCES control/test_servo_reference.cpp LABELS control)
poseservo_add_test(test_mpc_allocations SOURCES control/test_mpc_allocations.cpp LABELS control)

poseservo_add_test(test_mesh SOURCES geometry/test_mesh.cpp LABELS geometry)
poseservo_add_test(test_renderer SOURCES render/test_renderer.cpp LABELS render)
poseservo_add_test(test_sensor SOURCES render/test_sensor.cpp LABELS render)
poseservo_add_test(test_bop SOURCES dataset/test_bop.cpp LABELS dataset)
poseservo_add_test(test_bop_hostile SOURCES dataset/test_bop_hostile.cpp LABELS dataset)
# The generated hostile-input suite spans every reader (docs/RELIABILITY.md).
poseservo_add_test(test_hostile_suite SOURCES hostile/test_hostile_suite.cpp hostile/hostile_bop.cpp
                   hostile/hostile_files.cpp LABELS reliability LIBS nlohmann_json::nlohmann_json)
poseservo_add_test(test_synthetic_sequence SOURCES sim/test_synthetic_sequence.cpp LABELS sim)
poseservo_add_test(test_panda_servo SOURCES sim/test_panda_servo.cpp LABELS sim)
poseservo_add_test(test_servo_runtime SOURCES runtime/test_servo_runtime.cpp LABELS concurrency)
poseservo_add_test(test_object_motion_filter SOURCES runtime/test_object_motion_filter.cpp LABELS runtime)
poseservo_add_test(test_servo_target SOURCES runtime/test_servo_target.cpp LABELS runtime)
poseservo_add_test(test_cameras SOURCES runtime/test_cameras.cpp LABELS runtime LIBS opencv_videoio)
if(POSESERVO_HAVE_DDS)
  poseservo_add_test(test_ros2_messages SOURCES ros2/test_ros2_messages.cpp LABELS ros2)
  poseservo_add_test(test_ros2_dds SOURCES ros2/test_ros2_dds.cpp LABELS ros2 LIBS CycloneDDS::ddsc opencv_calib3d)
  # The raw wire structs, to check what a ROS 2 subscriber receives.
  target_include_directories(test_ros2_dds SYSTEM PRIVATE ${POSESERVO_IDL_OUT})
  add_dependencies(test_ros2_dds poseservo_ros2_idl_headers)
endif()
poseservo_add_test(test_mjpeg_avi SOURCES apps/test_mjpeg_avi.cpp LABELS apps)
if(POSESERVO_BUILD_APPS)
  poseservo_add_test(test_panda_servo_signal SOURCES apps/test_panda_servo_signal.cpp LABELS apps)
  target_compile_definitions(test_panda_servo_signal PRIVATE POSESERVO_PANDA_SERVO="$<TARGET_FILE:panda_servo>")
  add_dependencies(test_panda_servo_signal panda_servo)
  poseservo_add_test(test_app_signals SOURCES apps/test_app_signals.cpp LABELS apps LIBS nlohmann_json::nlohmann_json)
  target_compile_definitions(test_app_signals PRIVATE POSESERVO_SYNTH="$<TARGET_FILE:poseservo-synth>"
    POSESERVO_LOCALIZE="$<TARGET_FILE:poseservo-localize>" POSESERVO_TRACK="$<TARGET_FILE:poseservo-track>")
  add_dependencies(test_app_signals poseservo-synth poseservo-localize poseservo-track)
endif()
target_include_directories(test_mjpeg_avi PRIVATE ${PROJECT_SOURCE_DIR}/apps)
poseservo_add_test(test_command_line SOURCES apps/test_command_line.cpp LABELS apps)
target_include_directories(test_command_line PRIVATE ${PROJECT_SOURCE_DIR}/apps)
poseservo_add_test(test_pose_error SOURCES eval/test_pose_error.cpp LABELS eval)
poseservo_add_test(test_bop_evaluation SOURCES eval/test_bop_evaluation.cpp LABELS eval)
poseservo_add_test(test_view_model SOURCES perception/test_view_model.cpp LABELS perception)
poseservo_add_test(test_tracker SOURCES perception/test_tracker.cpp LABELS perception)
poseservo_add_test(test_tracker_motion SOURCES perception/test_tracker_motion.cpp LABELS perception)
poseservo_add_test(test_olt_threads SOURCES perception/test_olt_threads.cpp LABELS concurrency)
poseservo_add_test(test_olt SOURCES perception/test_olt.cpp LABELS perception)
poseservo_add_test(test_localizer SOURCES perception/test_localizer.cpp LABELS perception)
poseservo_add_test(test_ppf_model SOURCES perception/test_ppf_model.cpp LABELS perception)
poseservo_add_test(test_ppf_localizer SOURCES perception/test_ppf_localizer.cpp LABELS perception)
poseservo_add_test(test_socket_localizer SOURCES perception/test_socket_localizer.cpp LABELS concurrency LIBS nlohmann_json::nlohmann_json)

# The camera test checks projection against OpenCV's cv::projectPoints when OpenCV is there.
poseservo_find_opencv(OPTIONAL calib3d)
if(POSESERVO_OPENCV_calib3d_FOUND)
  poseservo_add_test(test_camera SOURCES core/test_camera.cpp LABELS core LIBS opencv_calib3d)
  target_compile_definitions(test_camera PRIVATE POSESERVO_HAVE_OPENCV=1)
else()
  poseservo_add_test(test_camera SOURCES core/test_camera.cpp LABELS core)
endif()

# The layering is enforced by the build (src/CMakeLists.txt stages each layer's allowed headers):
# a perception source that includes a control header does not compile, one that includes its own
# layer's headers does.
add_test(NAME layering_perception_cannot_include_control
  COMMAND ${CMAKE_CXX_COMPILER} -std=c++20 -fsyntax-only -I${POSESERVO_LAYER_STAGE}/perception
          ${CMAKE_CURRENT_SOURCE_DIR}/layering/perception_includes_control.cpp)
set_tests_properties(layering_perception_cannot_include_control PROPERTIES LABELS "layering"
  PASS_REGULAR_EXPRESSION "poseservo/control/servo.hpp: No such file")
add_test(NAME layering_perception_includes_core
  COMMAND ${CMAKE_CXX_COMPILER} -std=c++20 -fsyntax-only -I${POSESERVO_LAYER_STAGE}/perception
          ${CMAKE_CURRENT_SOURCE_DIR}/layering/perception_includes_core.cpp)
set_tests_properties(layering_perception_includes_core PROPERTIES LABELS "layering")

# Installs the library into the build tree and builds + runs a downstream project against it.
if(NOT POSESERVO_SANITIZE)
  add_test(NAME install_and_consume
    COMMAND ${CMAKE_COMMAND}
      -DPOSESERVO_BUILD_DIR=${PROJECT_BINARY_DIR}
      -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_test
      -DCMAKE_GENERATOR=${CMAKE_GENERATOR}
      -DBUILD_TYPE=${CMAKE_BUILD_TYPE}
      -DYOUR_ROBOT_SOURCE=${PROJECT_SOURCE_DIR}/docs/examples/your_robot.cpp
      -DYOUR_ROBOT_DOC=${PROJECT_SOURCE_DIR}/docs/YOUR_ROBOT.md
      -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
  set_tests_properties(install_and_consume PROPERTIES LABELS "install" TIMEOUT 600)
endif()

if(POSESERVO_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

# The fuzz targets replaying their seed corpora and regressions.
add_subdirectory(fuzz)
