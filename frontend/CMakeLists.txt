# The frontend: images to measurements (detection, tracking, initialisation, dataset readers).
# The only module that uses OpenCV. It depends on rba, never on split_map.
add_library(rba_frontend
  corner_grid.cc
  dataset.cc
  frontend_map.cc
  geometry.cc
  initializer.cc
  keyframe_inserter.cc
  landmark_search.cc
  map_join.cc
  feature_detector.cc
  frame_placer.cc
  orb_descriptors.cc
  patch_search.cc
  pose_optimizer.cc
  ptam_adjuster.cc
  relocaliser.cc
  saved_map.cc
  segmented_slam.cc
  slam_options.cc
  slam_system.cc
  synthetic_renderer.cc
  tracker.cc
  trajectory_refiner.cc
  two_view_initializer.cc
)
add_library(rba::frontend ALIAS rba_frontend)
set_target_properties(rba_frontend PROPERTIES EXPORT_NAME frontend)
target_include_directories(rba_frontend PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${RBA_INSTALL_INCLUDEDIR}>)
# OpenCV's imported targets carry their include directories (as system ones for us and for a
# consumer), so no path of this machine is written into the installed package.
target_link_libraries(rba_frontend PUBLIC rba::rba ${OpenCV_LIBS})

# The component `frontend` of the package: find_package(rba COMPONENTS frontend) finds OpenCV.
rba_install_component(rba_frontend frontend)
