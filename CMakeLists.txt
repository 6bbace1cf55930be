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
