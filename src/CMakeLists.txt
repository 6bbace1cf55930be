find_package(Threads REQUIRED)

add_library(poseservo
  core/binary_cache.cpp
  core/camera.cpp
  core/clock.cpp
  core/config.cpp
  core/data_path.cpp
  core/error.cpp
  core/fork_join.cpp
  core/lie.cpp
  core/log.cpp
  control/instantiate.cpp
  control/kkt.cpp
  control/servo.cpp
  geometry/mesh.cpp
  perception/localizer.cpp
  perception/olt.cpp
  perception/ppf_localizer.cpp
  perception/rgb_localizer.cpp
  perception/socket_localizer.cpp
  perception/tracker.cpp
  perception/view_model.cpp
  geometry/primitives.cpp
  render/renderer.cpp
  render/sensor.cpp
  dataset/bop.cpp
  eval/bop_evaluation.cpp
  eval/pose_error.cpp
  robot/algorithms.cpp
  sim/panda_servo.cpp
  sim/synthetic_sequence.cpp
  robot/model.cpp
  robot/urdf.cpp
)
add_library(poseservo::poseservo ALIAS poseservo)

target_include_directories(poseservo PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(poseservo PUBLIC cxx_std_20)
# SuiteSparse (UMFPACK) for the sparse KKT reference solver; Debian 12 ships no CMake package.
# UMFPACK is GPL-2.0+: binaries linked with it are covered by the GPL. OFF falls back to
# Eigen's SparseLU (MPL-2.0) and keeps the whole library under permissive licenses.
option(POSESERVO_WITH_UMFPACK "Factorise the KKT reference system with SuiteSparse UMFPACK (GPL-2.0+)" ON)
if(POSESERVO_WITH_UMFPACK)
  find_path(UMFPACK_INCLUDE_DIR umfpack.h PATH_SUFFIXES suitesparse REQUIRED)
  find_library(UMFPACK_LIBRARY umfpack REQUIRED)
  target_include_directories(poseservo SYSTEM PRIVATE ${UMFPACK_INCLUDE_DIR})
  target_link_libraries(poseservo PRIVATE ${UMFPACK_LIBRARY})
  target_compile_definitions(poseservo PRIVATE POSESERVO_WITH_UMFPACK=1)
endif()

# OpenCV images (cv::Mat) appear in the public headers; assimp, Embree and nlohmann-json do not.
target_link_libraries(poseservo
  PUBLIC Eigen3::Eigen Threads::Threads opencv_core opencv_imgproc opencv_imgcodecs
  PRIVATE yaml-cpp urdfdom::urdfdom_model assimp::assimp embree nlohmann_json::nlohmann_json
          $<BUILD_INTERFACE:poseservo_warnings>)
# Where the data/ files (panda.urdf) are, for tests and apps run from the build tree and after install.
target_compile_definitions(poseservo PRIVATE
  POSESERVO_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
  POSESERVO_INSTALL_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/poseservo")
# -fPIC would otherwise forbid inlining the small spatial-algebra templates into the explicitly
# instantiated algorithms (they could be interposed at load time): a 2x slowdown of RNEA.
target_compile_options(poseservo PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-semantic-interposition>)
set_target_properties(poseservo PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
  POSITION_INDEPENDENT_CODE ON)
