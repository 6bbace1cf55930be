# A downstream project: finds the installed poseservo and links it.
cmake_minimum_required(VERSION 3.22)
project(poseservo_consumer LANGUAGES CXX)
find_package(poseservo 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE poseservo::poseservo)
# The program of docs/YOUR_ROBOT.md (its own arm and camera in the servo loop): built, not run.
if(DEFINED YOUR_ROBOT_SOURCE)
  add_executable(your_robot ${YOUR_ROBOT_SOURCE})
  target_link_libraries(your_robot PRIVATE poseservo::poseservo)
endif()
