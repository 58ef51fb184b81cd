# Benchmarks: built with RBA_BUILD_BENCHMARKS, never registered with ctest (run them by hand).
#   chain_cost_benchmark: Google Benchmark of one ChainReprojectionCost / Functor Evaluate().
#   rba_scaling: global- vs relative-frame solve time over synthetic scenes of growing size.
#   rba_scism_turn: scale drift through a 90-degree turn, SCISM against full (Fig. 12c).
#   rba_scism_schedule: the cost of SCISM's schedule events against the map's size.
if(NOT TARGET gflags)
  find_package(gflags REQUIRED)
endif()

add_executable(chain_cost_benchmark chain_cost_benchmark.cc)
target_link_libraries(chain_cost_benchmark PRIVATE rba::rba benchmark::benchmark)

add_executable(rba_scaling scaling_benchmark.cc)
target_link_libraries(rba_scaling PRIVATE rba::rba gflags)

# rba_scism_turn: scale drift through a 90-degree turn, SCISM against full (Fig. 12c).
add_executable(rba_scism_turn scism_turn.cc)
target_link_libraries(rba_scism_turn PRIVATE rba_split_map gflags)
target_include_directories(rba_scism_turn PRIVATE ${PROJECT_SOURCE_DIR})

# rba_scism_schedule: the cost of SCISM's schedule events against the map's size (issue 15).
add_executable(rba_scism_schedule scism_schedule_benchmark.cc)
target_link_libraries(rba_scism_schedule PRIVATE rba_split_map gflags)
target_include_directories(rba_scism_schedule PRIVATE ${PROJECT_SOURCE_DIR})
