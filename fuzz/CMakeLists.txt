# libFuzzer targets, one per parser (fuzz/parsers.cc), built by scripts/fuzz.sh with clang
# (-DRBA_BUILD_FUZZERS=ON). They compile the readers' own sources, not the whole libraries,
# so that a fuzzing build does not instantiate Ceres' solver templates.
set(RBA_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer -g)
add_library(rba_fuzz_parsers STATIC
  parsers.cc
  ${PROJECT_SOURCE_DIR}/frontend/dataset.cc
  ${PROJECT_SOURCE_DIR}/rba/atomic_file.cc
  ${PROJECT_SOURCE_DIR}/rba/bal_io.cc
  ${PROJECT_SOURCE_DIR}/rba/camera.cc
  ${PROJECT_SOURCE_DIR}/rba/map.cc
  ${PROJECT_SOURCE_DIR}/rba/map_file.cc
  ${PROJECT_SOURCE_DIR}/rba/se3.cc
  ${PROJECT_SOURCE_DIR}/rba/text_io.cc
  ${PROJECT_SOURCE_DIR}/rba/trajectory_io.cc)
target_include_directories(rba_fuzz_parsers PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(rba_fuzz_parsers SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(rba_fuzz_parsers PUBLIC Eigen3::Eigen glog::glog ${OpenCV_LIBS})
target_compile_options(rba_fuzz_parsers PRIVATE ${RBA_FUZZ_FLAGS})
target_compile_features(rba_fuzz_parsers PUBLIC cxx_std_17)

foreach(parser bal calibration_yaml tum_list tum_trajectory euroc_csv euroc_sensor_yaml
               euroc_groundtruth kitti_calib kitti_times kitti_poses map_file map_file_body)
  add_executable(fuzz_${parser} parser_fuzzer.cc)
  target_compile_definitions(fuzz_${parser} PRIVATE RBA_FUZZ_PARSER="${parser}")
  target_compile_options(fuzz_${parser} PRIVATE ${RBA_FUZZ_FLAGS})
  target_link_options(fuzz_${parser} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_${parser} PRIVATE rba_fuzz_parsers)
endforeach()
