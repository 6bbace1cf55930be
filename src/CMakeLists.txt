find_package(Threads REQUIRED)

# One OBJECT library per layer, compiled against a staged include tree that holds only the layer's
# own headers and those of the layers below it (docs/ARCHITECTURE.md): an include that breaks the
# layering (perception -> control, say) fails to compile. The layers' objects make up the one
# library that users link, poseservo::poseservo.
set(POSESERVO_LAYER_STAGE ${PROJECT_BINARY_DIR}/layer_include)
set(POSESERVO_LAYER_STAGE ${POSESERVO_LAYER_STAGE} PARENT_SCOPE)

# poseservo_add_layer(NAME SOURCES... [BELOW layers...] [PUBLIC libs...] [PRIVATE libs...])
# BELOW lists every layer NAME may include, the ones below those too.
function(poseservo_add_layer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;BELOW;PUBLIC;PRIVATE" ${ARGN})
  set(stage ${POSESERVO_LAYER_STAGE}/${name})
  file(REMOVE_RECURSE ${stage})
  file(MAKE_DIRECTORY ${stage}/poseservo)
  foreach(layer ${name} ${ARG_BELOW})
    file(CREATE_LINK ${PROJECT_SOURCE_DIR}/include/poseservo/${layer} ${stage}/poseservo/${layer} SYMBOLIC)
  endforeach()
  add_library(poseservo_${name} OBJECT ${ARG_SOURCES})
  target_include_directories(poseservo_${name} PRIVATE ${stage})
  target_compile_features(poseservo_${name} PUBLIC cxx_std_20)
  set(below_targets)
  foreach(layer ${ARG_BELOW})
    list(APPEND below_targets poseservo_${layer})
  endforeach()
  target_link_libraries(poseservo_${name} PUBLIC ${below_targets} ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE} poseservo_warnings)
  # -fPIC would otherwise forbid inlining the small spatial-algebra templates into the explicitly
  # instantiated algorithms (they could be interposed at load time): a 2x slowdown of RNEA.
  target_compile_options(poseservo_${name} PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-semantic-interposition>)
  set_target_properties(poseservo_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

set(POSESERVO_OPENCV opencv_core opencv_imgproc opencv_imgcodecs)

poseservo_add_layer(core
  SOURCES core/atomic_file.cpp core/binary_cache.cpp core/camera.cpp core/clock.cpp core/config.cpp core/data_path.cpp
          core/error.cpp core/fork_join.cpp core/lie.cpp core/log.cpp core/thread_scheduling.cpp
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE yaml-cpp)
# Where the data/ files (panda.urdf) are, for tests and apps run from the build tree and after install.
target_compile_definitions(poseservo_core PRIVATE
  POSESERVO_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
  POSESERVO_INSTALL_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/poseservo")

poseservo_add_layer(geometry SOURCES geometry/mesh.cpp geometry/ply_check.cpp geometry/primitives.cpp
  BELOW core PUBLIC ${POSESERVO_OPENCV} PRIVATE assimp::assimp yaml-cpp)
poseservo_add_layer(render SOURCES render/renderer.cpp render/render_scene.cpp render/render_visibility.cpp render/sensor.cpp
  BELOW geometry core PRIVATE embree)
poseservo_add_layer(dataset SOURCES dataset/bop.cpp dataset/bop_images.cpp
  BELOW core PUBLIC ${POSESERVO_OPENCV} PRIVATE nlohmann_json::nlohmann_json)
poseservo_add_layer(robot SOURCES robot/algorithms.cpp robot/model.cpp robot/urdf.cpp
  BELOW core PRIVATE urdfdom::urdfdom_model)
poseservo_add_layer(control SOURCES control/instantiate.cpp control/kkt.cpp control/pose_integrator.cpp control/servo.cpp
  BELOW robot core)
poseservo_add_layer(perception
  SOURCES perception/localizer.cpp perception/olt.cpp perception/ppf_localizer.cpp perception/ppf_scene.cpp perception/ppf_voting.cpp
          perception/ppf_faces.cpp perception/ppf_interpretation.cpp perception/ppf_model.cpp
          perception/ppf_verification.cpp
          perception/rgb_localizer.cpp perception/socket_localizer.cpp perception/tracker.cpp
          perception/tracker_modalities.cpp
          perception/view_model.cpp
  BELOW render geometry core PRIVATE nlohmann_json::nlohmann_json)
poseservo_add_layer(eval SOURCES eval/bop_evaluation.cpp eval/pose_error.cpp
  BELOW dataset render geometry core)
poseservo_add_layer(runtime
  SOURCES runtime/estimate_gate.cpp runtime/object_motion_filter.cpp runtime/recorded_camera.cpp
          runtime/servo_log.cpp runtime/servo_runtime.cpp runtime/servo_target.cpp
          runtime/stop_signal.cpp runtime/torque_law.cpp runtime/video_camera.cpp
  BELOW perception control robot dataset render geometry core PRIVATE opencv_videoio nlohmann_json::nlohmann_json)
if(POSESERVO_HAVE_MUJOCO)
  set(POSESERVO_MUJOCO_SOURCE sim/mujoco_panda.cpp)
else()
  set(POSESERVO_MUJOCO_SOURCE sim/mujoco_panda_unavailable.cpp)
endif()
if(POSESERVO_HAVE_MUJOCO_RENDERING)
  list(APPEND POSESERVO_MUJOCO_SOURCE sim/mujoco_camera.cpp)
else()
  list(APPEND POSESERVO_MUJOCO_SOURCE sim/mujoco_camera_unavailable.cpp)
endif()
poseservo_add_layer(sim
  SOURCES sim/hand_camera.cpp sim/mujoco_mjcf.cpp ${POSESERVO_MUJOCO_SOURCE} sim/panda_servo.cpp sim/servo_scene.cpp
          sim/simulated_robot.cpp sim/synthetic_sequence.cpp
  BELOW runtime perception control robot dataset render geometry core PRIVATE nlohmann_json::nlohmann_json)
if(POSESERVO_HAVE_MUJOCO)
  target_include_directories(poseservo_sim SYSTEM PRIVATE ${POSESERVO_MUJOCO_INCLUDE_DIR})
endif()
if(POSESERVO_HAVE_MUJOCO_RENDERING)
  target_include_directories(poseservo_sim SYSTEM PRIVATE ${POSESERVO_EGL_INCLUDE_DIR})
endif()

# ROS 2 over Cyclone DDS: the message types are generated from src/ros2/ros2_messages.idl at build
# time (plain C structs and type descriptors), compiled apart from the layer's C++.
if(POSESERVO_HAVE_DDS)
  file(MAKE_DIRECTORY ${POSESERVO_IDL_OUT})
  add_custom_command(
    OUTPUT ${POSESERVO_IDL_OUT}/ros2_messages.c ${POSESERVO_IDL_OUT}/ros2_messages.h
    # -t: no XTypes type information, so that peers match on the type name as rmw_cyclonedds does.
    COMMAND ${POSESERVO_IDLC} -t -x final -o ${POSESERVO_IDL_OUT} ${CMAKE_CURRENT_SOURCE_DIR}/ros2/ros2_messages.idl
    DEPENDS ros2/ros2_messages.idl
    COMMENT "idlc: the ROS 2 message types")
  add_custom_target(poseservo_ros2_idl_headers DEPENDS ${POSESERVO_IDL_OUT}/ros2_messages.h)
  add_library(poseservo_ros2_idl OBJECT ${POSESERVO_IDL_OUT}/ros2_messages.c)
  target_link_libraries(poseservo_ros2_idl PRIVATE CycloneDDS::ddsc)
  set_target_properties(poseservo_ros2_idl PROPERTIES POSITION_INDEPENDENT_CODE ON)
  poseservo_add_layer(ros2
    SOURCES ros2/dds_camera.cpp ros2/dds_publishers.cpp ros2/messages.cpp ros2/pose_stream.cpp ros2/stamp_pairer.cpp
            ${POSESERVO_IDL_OUT}/ros2_messages.h
    BELOW runtime perception control robot dataset render geometry core PRIVATE CycloneDDS::ddsc opencv_calib3d)
  target_include_directories(poseservo_ros2 SYSTEM PRIVATE ${POSESERVO_IDL_OUT})
endif()

# SuiteSparse (UMFPACK) for the sparse KKT reference solver; Debian 12 ships no CMake package.
# UMFPACK is GPL-2.0+: binaries linked with it are covered by the GPL. OFF falls back to
# Eigen's SparseLU (MPL-2.0) and keeps the whole library under permissive licenses.
option(POSESERVO_WITH_UMFPACK "Factorise the KKT reference system with SuiteSparse UMFPACK (GPL-2.0+)" ON)
if(POSESERVO_WITH_UMFPACK)
  find_path(UMFPACK_INCLUDE_DIR umfpack.h PATH_SUFFIXES suitesparse REQUIRED)
  find_library(UMFPACK_LIBRARY umfpack REQUIRED)
  target_include_directories(poseservo_control SYSTEM PRIVATE ${UMFPACK_INCLUDE_DIR})
  target_compile_definitions(poseservo_control PRIVATE POSESERVO_WITH_UMFPACK=1)
endif()

set(POSESERVO_LAYERS core geometry render dataset robot control perception eval runtime sim)
if(POSESERVO_HAVE_DDS)
  list(APPEND POSESERVO_LAYERS ros2)
endif()
set(layer_objects)
foreach(layer ${POSESERVO_LAYERS})
  list(APPEND layer_objects $<TARGET_OBJECTS:poseservo_${layer}>)
endforeach()
if(POSESERVO_HAVE_DDS)
  list(APPEND layer_objects $<TARGET_OBJECTS:poseservo_ros2_idl>)
endif()
add_library(poseservo ${layer_objects})
add_library(poseservo::poseservo ALIAS poseservo)
target_include_directories(poseservo PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(poseservo PUBLIC cxx_std_20)
# OpenCV images (cv::Mat) appear in the public headers; assimp, Embree and nlohmann-json do not.
target_link_libraries(poseservo
  PUBLIC Eigen3::Eigen Threads::Threads ${POSESERVO_OPENCV}
  PRIVATE yaml-cpp urdfdom::urdfdom_model assimp::assimp embree nlohmann_json::nlohmann_json opencv_videoio)
if(POSESERVO_WITH_UMFPACK)
  target_link_libraries(poseservo PRIVATE ${UMFPACK_LIBRARY})
endif()
if(POSESERVO_HAVE_MUJOCO)
  target_link_libraries(poseservo PRIVATE ${POSESERVO_MUJOCO_LIBRARY})
endif()
if(POSESERVO_HAVE_MUJOCO_RENDERING)
  target_link_libraries(poseservo PRIVATE ${POSESERVO_EGL_LIBRARY})
endif()
if(POSESERVO_HAVE_DDS)
  target_link_libraries(poseservo PRIVATE CycloneDDS::ddsc opencv_calib3d)
endif()
set_target_properties(poseservo PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
  POSITION_INDEPENDENT_CODE ON)
