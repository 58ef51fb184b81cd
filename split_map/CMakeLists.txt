# SCISM (conditionally independent split mapping): the partition of a relative-frame map into
# the local and bulk problems. Depends on rba only, never on frontend.
add_library(rba_split_map
  partition.cc
  scism_schedule.cc
  scism_mapper.cc
  scism_adjuster.cc
  submap_adjuster.cc
)
add_library(rba::split_map ALIAS rba_split_map)
set_target_properties(rba_split_map PROPERTIES EXPORT_NAME split_map)
target_include_directories(rba_split_map PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${RBA_INSTALL_INCLUDEDIR}>)
find_package(Threads REQUIRED)
target_link_libraries(rba_split_map PUBLIC rba::rba Threads::Threads)

# The component `split_map` of the package (needs Threads, not OpenCV).
rba_install_component(rba_split_map split_map)
