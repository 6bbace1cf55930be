# A downstream project: finds the installed poseservo and links it.
cmake_minimum_required(VERSION 3.22)
project(poseservo_consumer LANGUAGES CXX)
find_package(poseservo 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE poseservo::poseservo)
