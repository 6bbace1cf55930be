# Google Benchmark programs: built with the tests, never run by ctest (timings are not tests).
find_package(benchmark REQUIRED)
add_executable(bench_core bench_core.cpp)
target_link_libraries(bench_core PRIVATE poseservo::poseservo benchmark::benchmark poseservo_warnings)

add_executable(bench_robot bench_robot.cpp)
target_link_libraries(bench_robot PRIVATE poseservo::poseservo benchmark::benchmark poseservo_warnings)

add_executable(bench_control bench_control.cpp)
target_link_libraries(bench_control PRIVATE poseservo::poseservo benchmark::benchmark poseservo_warnings)

add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE poseservo::poseservo benchmark::benchmark poseservo_warnings)
target_compile_definitions(bench_render PRIVATE POSESERVO_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(bench_eval bench_eval.cpp)
target_link_libraries(bench_eval PRIVATE poseservo::poseservo benchmark::benchmark poseservo_warnings)

add_executable(bench_perception bench_perception.cpp)
target_link_libraries(bench_perception PRIVATE poseservo::poseservo benchmark::benchmark poseservo_warnings)
# The orbiting camera of the perception tests' scene (tests/support/box_scene.hpp).
target_include_directories(bench_perception PRIVATE ${PROJECT_SOURCE_DIR}/tests)

add_executable(bench_sim bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE poseservo::poseservo benchmark::benchmark poseservo_warnings)

if(POSESERVO_HAVE_DDS)
  add_executable(bench_ros2 bench_ros2.cpp)
  target_link_libraries(bench_ros2 PRIVATE poseservo::poseservo benchmark::benchmark poseservo_warnings)
endif()
