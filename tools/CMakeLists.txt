add_library(rba_tools_common STATIC json_report.cc solver_flags.cc)
target_link_libraries(rba_tools_common PUBLIC rba::rba gflags)
target_include_directories(rba_tools_common PUBLIC ${PROJECT_SOURCE_DIR})

add_executable(rba_solve rba_solve.cc)
target_link_libraries(rba_solve PRIVATE rba_tools_common)

install(TARGETS rba_solve RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
