# Finds the OpenCV modules poseservo uses and makes sure the targets opencv_<module> exist.
# Debian's per-module packages (libopencv-core-dev, ...) ship no OpenCVConfig.cmake; only the
# libopencv-dev meta package does, and it pulls in every module (VTK, Qt, ...). So when no
# OpenCV package is found, each module is located directly and imported under OpenCV's own
# target name, which keeps both ways interchangeable.
#   poseservo_find_opencv(REQUIRED core imgproc) / poseservo_find_opencv(OPTIONAL calib3d)
# sets POSESERVO_OPENCV_<module>_FOUND for each module.
function(poseservo_find_opencv mode)
  set(modules ${ARGN})
  find_path(POSESERVO_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4)
  foreach(module IN LISTS modules)
    if(TARGET opencv_${module})
      set(POSESERVO_OPENCV_${module}_FOUND TRUE PARENT_SCOPE)
      continue()
    endif()
    find_library(POSESERVO_OPENCV_${module}_LIBRARY opencv_${module})
    if(POSESERVO_OPENCV_INCLUDE_DIR AND POSESERVO_OPENCV_${module}_LIBRARY)
      add_library(opencv_${module} SHARED IMPORTED GLOBAL)
      set_target_properties(opencv_${module} PROPERTIES
        IMPORTED_LOCATION "${POSESERVO_OPENCV_${module}_LIBRARY}"
        INTERFACE_INCLUDE_DIRECTORIES "${POSESERVO_OPENCV_INCLUDE_DIR}")
      set(POSESERVO_OPENCV_${module}_FOUND TRUE PARENT_SCOPE)
    elseif(mode STREQUAL "REQUIRED")
      message(FATAL_ERROR "OpenCV module '${module}' not found (Debian: apt-get install libopencv-${module}-dev)")
    else()
      set(POSESERVO_OPENCV_${module}_FOUND FALSE PARENT_SCOPE)
    endif()
  endforeach()
endfunction()
