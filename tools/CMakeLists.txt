add_library(rba_tools_common STATIC input_flags.cc interrupt.cc json_report.cc output_set.cc
            run_outputs.cc solver_flags.cc svg_plot.cc csv_table.cc tool_flags.cc html_report.cc
            run_progress.cc)
target_link_libraries(rba_tools_common PUBLIC rba::rba gflags)
target_compile_definitions(rba_tools_common PRIVATE RBA_VERSION="${PROJECT_VERSION}")
target_include_directories(rba_tools_common PUBLIC ${PROJECT_SOURCE_DIR})

add_executable(rba_solve rba_solve.cc)
target_link_libraries(rba_solve PRIVATE rba_tools_common)

add_executable(rba_bench rba_bench.cc)
target_link_libraries(rba_bench PRIVATE rba_tools_common)

add_executable(rba_reconstruct rba_reconstruct.cc segment_outputs.cc map_colours.cc)
target_link_libraries(rba_reconstruct PRIVATE rba_tools_common rba_frontend rba_split_map)

add_executable(rba_render rba_render.cc)
target_link_libraries(rba_render PRIVATE rba_tools_common rba_frontend gflags)

add_executable(rba_plot rba_plot.cc)
target_link_libraries(rba_plot PRIVATE rba_tools_common)

add_executable(rba_eval rba_eval.cc)
target_link_libraries(rba_eval PRIVATE rba_tools_common rba_frontend)

install(TARGETS rba_eval rba_plot rba_solve rba_bench rba_reconstruct rba_render RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
