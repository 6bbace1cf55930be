# Installs headers, the library and a CMake package so that downstream projects can write
#   find_package(poseservo REQUIRED)  target_link_libraries(app PRIVATE poseservo::poseservo)
include(CMakePackageConfigHelpers)

# The ros2/ headers only when the layer is built (poseservo_HAVE_ROS2 in the package).
if(POSESERVO_HAVE_DDS)
  set(poseservo_excluded_headers)
else()
  set(poseservo_excluded_headers PATTERN "ros2" EXCLUDE)
endif()
install(DIRECTORY include/poseservo DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.hpp" PATTERN "*.hxx" ${poseservo_excluded_headers})
install(TARGETS poseservo EXPORT poseservoTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT poseservoTargets NAMESPACE poseservo::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/poseservo)

configure_package_config_file(cmake/poseservoConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/poseservoConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/poseservo)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/poseservoConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/poseservoConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/poseservoConfigVersion.cmake
              ${CMAKE_CURRENT_SOURCE_DIR}/cmake/PoseservoOpenCV.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/poseservo)

install(FILES data/panda.urdf DESTINATION ${CMAKE_INSTALL_DATADIR}/poseservo)
install(DIRECTORY data/objects DESTINATION ${CMAKE_INSTALL_DATADIR}/poseservo)
