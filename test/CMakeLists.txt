include(GoogleTest)
function(rba_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE rba::rba GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE RBA_DEFAULT_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

# A test of the frontend (links OpenCV through rba_frontend).
function(frontend_test name)
  rba_test(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE rba_frontend)
endfunction()

rba_test(se3_test rba/se3_test.cc)
rba_test(chain_reprojection_error_test rba/chain_reprojection_error_test.cc)
rba_test(keyframe_tree_test rba/keyframe_tree_test.cc)
rba_test(atomic_file_test rba/atomic_file_test.cc)
rba_test(bal_io_test rba/bal_io_test.cc)
rba_test(bundle_adjuster_test rba/bundle_adjuster_test.cc)
rba_test(linear_solver_choice_test rba/linear_solver_choice_test.cc)
rba_test(schur_minimizer_test rba/schur_minimizer_test.cc)
rba_test(synthetic_scene_test rba/synthetic_scene_test.cc)
rba_test(scale_anchor_manifold_test rba/scale_anchor_manifold_test.cc)
rba_test(map_adjuster_test rba/map_adjuster_test.cc)
rba_test(map_file_test rba/map_file_test.cc)
rba_test(sim3_ransac_test rba/sim3_ransac_test.cc)
rba_test(id_test rba/id_test.cc)
# The ids do not convert into each other: a ctest run of the compiler on id_compile_test.cc, with
# rba's include directories and definitions (transitive: Eigen's, Ceres', glog's), that passes
# only when the correct calls compile and each swapped or mistaken id is refused.
set(RBA_ID_INCLUDES "$<TARGET_PROPERTY:rba,INTERFACE_INCLUDE_DIRECTORIES>")
set(RBA_ID_DEFINES "$<TARGET_PROPERTY:rba,INTERFACE_COMPILE_DEFINITIONS>")
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/id_compile_test_flags.txt CONTENT
     "$<$<BOOL:${RBA_ID_INCLUDES}>:\"-I$<JOIN:${RBA_ID_INCLUDES},\"\n\"-I>\"\n>$<$<BOOL:${RBA_ID_DEFINES}>:\"-D$<JOIN:${RBA_ID_DEFINES},\"\n\"-D>\"\n>")
add_test(NAME id_compile_test
         COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER}
                 -DFLAGS_FILE=${CMAKE_CURRENT_BINARY_DIR}/id_compile_test_flags.txt
                 -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/rba/id_compile_test.cc
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/rba/id_compile_test.cmake)
if(TARGET rba_tools_common)  # Tests of the tools' helpers (RBA_BUILD_TOOLS).
  rba_test(svg_plot_test tools/svg_plot_test.cc)
  target_link_libraries(svg_plot_test PRIVATE rba_tools_common)
  rba_test(csv_table_test tools/csv_table_test.cc)
  target_link_libraries(csv_table_test PRIVATE rba_tools_common)
  rba_test(output_set_test tools/output_set_test.cc)
  target_link_libraries(output_set_test PRIVATE rba_tools_common)
  rba_test(json_report_test tools/json_report_test.cc)
  target_link_libraries(json_report_test PRIVATE rba_tools_common)
  rba_test(html_report_test tools/html_report_test.cc)
  target_link_libraries(html_report_test PRIVATE rba_tools_common)
  rba_test(run_progress_test tools/run_progress_test.cc)
  target_link_libraries(run_progress_test PRIVATE rba_tools_common)
endif()
if(TARGET rba_reconstruct)  # The command line itself, run as a user runs it.
  rba_test(rba_reconstruct_test tools/rba_reconstruct_test.cc)
  add_dependencies(rba_reconstruct_test rba_reconstruct rba_render)
  target_compile_definitions(rba_reconstruct_test PRIVATE
                             RBA_RECONSTRUCT_PATH="$<TARGET_FILE:rba_reconstruct>"
                             RBA_RENDER_PATH="$<TARGET_FILE:rba_render>")
  rba_test(tool_outputs_test tools/tool_outputs_test.cc)
  add_dependencies(tool_outputs_test rba_solve rba_render rba_bench)
  target_compile_definitions(tool_outputs_test PRIVATE
                             RBA_SOLVE_PATH="$<TARGET_FILE:rba_solve>"
                             RBA_RENDER_PATH="$<TARGET_FILE:rba_render>"
                             RBA_BENCH_PATH="$<TARGET_FILE:rba_bench>")
  frontend_test(own_video_test tools/own_video_test.cc)
  add_dependencies(own_video_test rba_render rba_reconstruct rba_eval)
  target_compile_definitions(own_video_test PRIVATE RBA_RENDER_PATH="$<TARGET_FILE:rba_render>"
                             RBA_RECONSTRUCT_PATH="$<TARGET_FILE:rba_reconstruct>"
                             RBA_EVAL_PATH="$<TARGET_FILE:rba_eval>")
  rba_test(tool_cli_test tools/tool_cli_test.cc)
  add_dependencies(tool_cli_test rba_solve rba_eval rba_plot)
  target_compile_definitions(tool_cli_test PRIVATE RBA_SOLVE_PATH="$<TARGET_FILE:rba_solve>"
                             RBA_EVAL_PATH="$<TARGET_FILE:rba_eval>"
                             RBA_PLOT_PATH="$<TARGET_FILE:rba_plot>")
  # report.html in headless Chromium (skipped without chromium, except under CI).
  rba_test(report_render_test tools/report_render_test.cc)
  add_dependencies(report_render_test rba_reconstruct rba_bench)
  target_compile_definitions(report_render_test PRIVATE
                             RBA_RECONSTRUCT_PATH="$<TARGET_FILE:rba_reconstruct>"
                             RBA_BENCH_PATH="$<TARGET_FILE:rba_bench>")
endif()
rba_test(camera_test rba/camera_test.cc)
rba_test(colmap_io_test rba/colmap_io_test.cc)
rba_test(bal_export_test rba/bal_export_test.cc)
frontend_test(two_view_initializer_test frontend/two_view_initializer_test.cc)
frontend_test(feature_detector_test frontend/feature_detector_test.cc)
frontend_test(patch_search_test frontend/patch_search_test.cc)
frontend_test(orb_descriptors_test frontend/orb_descriptors_test.cc)
frontend_test(pose_optimizer_test frontend/pose_optimizer_test.cc)
frontend_test(synthetic_renderer_test frontend/synthetic_renderer_test.cc)
rba_test(trajectory_io_test rba/trajectory_io_test.cc)
frontend_test(dataset_test frontend/dataset_test.cc)
frontend_test(geometry_test frontend/geometry_test.cc)
frontend_test(frontend_map_test frontend/frontend_map_test.cc)
frontend_test(keyframe_inserter_test frontend/keyframe_inserter_test.cc)
frontend_test(epipolar_scan_test frontend/epipolar_scan_test.cc)
frontend_test(ptam_adjuster_test frontend/ptam_adjuster_test.cc)
frontend_test(slam_system_test frontend/slam_system_test.cc)
frontend_test(slam_drive_test frontend/slam_drive_test.cc)
frontend_test(tracker_test frontend/tracker_test.cc)
frontend_test(relocaliser_test frontend/relocaliser_test.cc)
frontend_test(map_join_test frontend/map_join_test.cc)
frontend_test(segmented_slam_test frontend/segmented_slam_test.cc)
frontend_test(saved_map_test frontend/saved_map_test.cc)
frontend_test(frame_placer_test frontend/frame_placer_test.cc)
frontend_test(trajectory_refiner_test frontend/trajectory_refiner_test.cc)
frontend_test(initializer_test frontend/initializer_test.cc)
frontend_test(keyframe_triangulation_test frontend/keyframe_triangulation_test.cc)

# The installed package works for another CMake project: its components, and examples/ built
# against it and run. A sanitized build's consumers link with the same sanitizer flags.
string(REPLACE ";" " " RBA_CONSUMER_FLAGS "${RBA_SANITIZER_FLAGS}")
add_test(NAME package_examples
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package/run.sh ${PROJECT_BINARY_DIR}
                 "${RBA_CONSUMER_FLAGS}" "${PROJECT_SOURCE_DIR}/../shared/data")

rba_test(partition_test split_map/partition_test.cc)
target_link_libraries(partition_test PRIVATE rba_split_map)

rba_test(scism_schedule_test split_map/scism_schedule_test.cc)
target_link_libraries(scism_schedule_test PRIVATE rba_split_map)

rba_test(scism_mapper_test split_map/scism_mapper_test.cc)
target_link_libraries(scism_mapper_test PRIVATE rba_split_map)

rba_test(scism_adjuster_test split_map/scism_adjuster_test.cc)
target_link_libraries(scism_adjuster_test PRIVATE rba_split_map)

rba_test(submap_adjuster_test split_map/submap_adjuster_test.cc)
target_link_libraries(submap_adjuster_test PRIVATE rba_split_map)

# pyrba from Python with numpy (python/CMakeLists.txt builds it when pybind11 is found).
if(TARGET pyrba)
  add_test(NAME pyrba_test
           COMMAND ${RBA_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/pyrba_test.py
                   $<TARGET_FILE_DIR:pyrba> ${PROJECT_SOURCE_DIR}/../shared/data)
  if(RBA_SANITIZER STREQUAL "address")
    # An instrumented module in an uninstrumented interpreter: the sanitizers' runtimes must be
    # loaded first, and the interpreter's own allocations at exit are not ours to report.
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so
                    OUTPUT_VARIABLE RBA_LIBASAN OUTPUT_STRIP_TRAILING_WHITESPACE)
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libubsan.so
                    OUTPUT_VARIABLE RBA_LIBUBSAN OUTPUT_STRIP_TRAILING_WHITESPACE)
    set_tests_properties(pyrba_test PROPERTIES ENVIRONMENT
      "LD_PRELOAD=${RBA_LIBASAN}:${RBA_LIBUBSAN};ASAN_OPTIONS=halt_on_error=1 detect_leaks=0 exitcode=66 verify_asan_link_order=0")
  endif()
endif()
