# Thin executables on top of the library.
add_executable(poseservo_pipeline_demo pipeline_demo.cpp)
target_link_libraries(poseservo_pipeline_demo PRIVATE poseservo::poseservo poseservo_warnings)
install(TARGETS poseservo_pipeline_demo RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(poseservo-synth synth.cpp)
target_link_libraries(poseservo-synth PRIVATE poseservo::poseservo poseservo_warnings)
install(TARGETS poseservo-synth RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(poseservo-eval eval.cpp)
target_link_libraries(poseservo-eval PRIVATE poseservo::poseservo nlohmann_json::nlohmann_json poseservo_warnings)
install(TARGETS poseservo-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(poseservo-track track.cpp)
target_link_libraries(poseservo-track PRIVATE poseservo::poseservo nlohmann_json::nlohmann_json poseservo_warnings)
install(TARGETS poseservo-track RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(poseservo-localize localize.cpp)
target_link_libraries(poseservo-localize PRIVATE poseservo::poseservo nlohmann_json::nlohmann_json poseservo_warnings)
install(TARGETS poseservo-localize RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(poseservo-olt olt_experiment.cpp)
target_link_libraries(poseservo-olt PRIVATE poseservo::poseservo nlohmann_json::nlohmann_json poseservo_warnings)
install(TARGETS poseservo-olt RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The main job: closed-loop visual servoing of a simulated Panda.
add_executable(panda_servo panda_servo.cpp)
target_link_libraries(panda_servo PRIVATE poseservo::poseservo nlohmann_json::nlohmann_json poseservo_warnings)
install(TARGETS panda_servo RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# ROS 2 over Cyclone DDS (when the ros2/ layer is built): a tracking node and a camera player.
if(POSESERVO_HAVE_DDS)
  add_executable(poseservo-ros2-track ros2_track.cpp)
  target_link_libraries(poseservo-ros2-track PRIVATE poseservo::poseservo poseservo_warnings)
  add_executable(poseservo-ros2-play ros2_play.cpp)
  target_link_libraries(poseservo-ros2-play PRIVATE poseservo::poseservo poseservo_warnings)
  install(TARGETS poseservo-ros2-track poseservo-ros2-play RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
