find_package(Threads REQUIRED)

add_library(poseservo
  core/camera.cpp
  core/clock.cpp
  core/config.cpp
  core/error.cpp
  core/lie.cpp
  core/log.cpp
)
add_library(poseservo::poseservo ALIAS poseservo)

target_include_directories(poseservo PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(poseservo PUBLIC cxx_std_20)
target_link_libraries(poseservo
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE yaml-cpp $<BUILD_INTERFACE:poseservo_warnings>)
set_target_properties(poseservo PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
  POSITION_INDEPENDENT_CODE ON)
