cmake_minimum_required(VERSION 3.22)
project(poseservo VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Visual servoing of a robot arm on 6D object poses: localizer, tracker, OLT, MPC")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BUILD_SHARED_LIBS "Build poseservo as a shared library" ON)
option(POSESERVO_BUILD_TESTS "Build the GoogleTest suite" ON)
option(POSESERVO_BUILD_BENCHMARKS "Build the Google Benchmark programs (not run by ctest)" ON)
option(POSESERVO_BUILD_APPS "Build the executables in apps/" ON)
option(POSESERVO_FUZZ "Build the libFuzzer targets of tests/fuzz (Clang, with POSESERVO_SANITIZE=address)" OFF)
set(POSESERVO_SANITIZE "" CACHE STRING "Sanitizer build: '', 'address' (ASan+UBSan) or 'thread' (TSan)")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(PoseservoWarnings)
include(PoseservoSanitizers)
if(POSESERVO_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "POSESERVO_FUZZ needs Clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)  # coverage feedback from every layer
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(urdfdom REQUIRED)
include(PoseservoOpenCV)
poseservo_find_opencv(REQUIRED core imgproc imgcodecs videoio)
find_package(assimp 5 REQUIRED)
find_package(embree 3 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# MuJoCo (libmujoco-dev, optional): the cross-checks of the dynamics. Found by header and library,
# not by its CMake package, whose target names a qhull include folder Debian does not install.
find_path(POSESERVO_MUJOCO_INCLUDE_DIR mujoco/mujoco.h)
find_library(POSESERVO_MUJOCO_LIBRARY mujoco)
if(POSESERVO_MUJOCO_INCLUDE_DIR AND POSESERVO_MUJOCO_LIBRARY)
  set(POSESERVO_HAVE_MUJOCO ON)
  add_library(poseservo_mujoco INTERFACE)
  target_include_directories(poseservo_mujoco SYSTEM INTERFACE ${POSESERVO_MUJOCO_INCLUDE_DIR})
  target_link_libraries(poseservo_mujoco INTERFACE ${POSESERVO_MUJOCO_LIBRARY})
  message(STATUS "MuJoCo: ${POSESERVO_MUJOCO_LIBRARY}")
else()
  set(POSESERVO_HAVE_MUJOCO OFF)
  message(STATUS "MuJoCo not found (libmujoco-dev): its cross-checks are not built")
endif()
# EGL (libegl-dev): MuJoCo's headless rendering (sim/mujoco_camera.hpp).
find_path(POSESERVO_EGL_INCLUDE_DIR EGL/egl.h)
find_library(POSESERVO_EGL_LIBRARY EGL)
if(POSESERVO_HAVE_MUJOCO AND POSESERVO_EGL_INCLUDE_DIR AND POSESERVO_EGL_LIBRARY)
  set(POSESERVO_HAVE_MUJOCO_RENDERING ON)
else()
  set(POSESERVO_HAVE_MUJOCO_RENDERING OFF)
endif()

# Cyclone DDS (cyclonedds-dev, and cyclonedds-tools for the idlc compiler; optional): ROS 2 topics
# without ROS, the ros2/ layer and the poseservo-ros2-* apps (docs/ROS2.md).
option(POSESERVO_WITH_DDS "Build the ROS 2 over Cyclone DDS layer when Cyclone DDS is found" ON)
set(POSESERVO_HAVE_DDS OFF)
if(POSESERVO_WITH_DDS)
  find_package(CycloneDDS 0.10 CONFIG QUIET)
  find_program(POSESERVO_IDLC idlc)
  if(CycloneDDS_FOUND AND POSESERVO_IDLC)
    set(POSESERVO_HAVE_DDS ON)
    enable_language(C)  # idlc's generated type descriptors
    poseservo_find_opencv(REQUIRED calib3d)  # undistortion of rational_polynomial cameras
    set(POSESERVO_IDL_OUT ${PROJECT_BINARY_DIR}/src/ros2_idl)  # idlc's output
    message(STATUS "Cyclone DDS ${CycloneDDS_VERSION}: the ROS 2 layer is built (idlc: ${POSESERVO_IDLC})")
  else()
    message(STATUS "Cyclone DDS or idlc not found (cyclonedds-dev, cyclonedds-tools): no ROS 2 layer")
  endif()
endif()

add_subdirectory(src)
if(POSESERVO_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

if(POSESERVO_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(POSESERVO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(PoseservoInstall)
