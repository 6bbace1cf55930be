# Fuzz targets, one per reader (docs/RELIABILITY.md). With POSESERVO_FUZZ (Clang, ASan+UBSan):
# libFuzzer executables, run for a bounded time by .ci/run (tests/fuzz/run.sh). In the ordinary
# test build: the same targets replay their seed corpus (corpus/<target>/) and every crash found
# so far (regressions/<target>/) as ctest tests.
set(POSESERVO_FUZZ_TARGETS bop_json results_csv ply urdf yaml_config depth_png socket_answer)
if(POSESERVO_HAVE_DDS)
  list(APPEND POSESERVO_FUZZ_TARGETS ros2_image)
endif()

if(POSESERVO_FUZZ)
  # `--target fuzz_all` builds the fuzzers and only the layers they read with.
  add_custom_target(fuzz_all)
  foreach(target ${POSESERVO_FUZZ_TARGETS})
    add_dependencies(fuzz_all fuzz_${target})
    add_executable(fuzz_${target} fuzz_${target}.cpp)
    target_include_directories(fuzz_${target} PRIVATE ${PROJECT_SOURCE_DIR}/include)
    # Object libraries give their objects only to targets that name them: every layer a reader needs.
    target_link_libraries(fuzz_${target} PRIVATE poseservo_core poseservo_geometry poseservo_dataset
                          poseservo_robot poseservo_render poseservo_perception)
    if(target STREQUAL "ros2_image")
      target_link_libraries(fuzz_${target} PRIVATE poseservo_ros2 poseservo_ros2_idl CycloneDDS::ddsc opencv_calib3d)
    endif()
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
else()
  foreach(target ${POSESERVO_FUZZ_TARGETS})
    add_executable(fuzz_replay_${target} fuzz_${target}.cpp replay_main.cpp)
    target_link_libraries(fuzz_replay_${target} PRIVATE poseservo::poseservo poseservo_warnings)
    target_include_directories(fuzz_replay_${target} PRIVATE ${PROJECT_SOURCE_DIR}/include)
    add_test(NAME fuzz_replay_${target}
             COMMAND fuzz_replay_${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target}
                     ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
    # Leaks inside assimp and urdfdom on their error paths are theirs (tests/lsan.supp).
    set_tests_properties(fuzz_replay_${target} PROPERTIES LABELS fuzz ENVIRONMENT
                         "TMPDIR=${CMAKE_CURRENT_BINARY_DIR};LSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tests/lsan.supp")
  endforeach()
endif()
