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
  feature_detector.cc
  orb_descriptors.cc
  patch_search.cc
  pose_optimizer.cc
  ptam_adjuster.cc
  relocaliser.cc
  segmented_slam.cc
  slam_options.cc
  slam_system.cc
  synthetic_renderer.cc
  tracker.cc
  two_view_initializer.cc
)
add_library(rba::frontend ALIAS rba_frontend)
set_target_properties(rba_frontend PROPERTIES EXPORT_NAME frontend)
target_include_directories(rba_frontend PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(rba_frontend PUBLIC rba::rba ${OpenCV_LIBS})
target_include_directories(rba_frontend SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

install(TARGETS rba_frontend EXPORT rbaTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/frontend
  FILES_MATCHING PATTERN "*.h")
