add_library(rba
  atomic_file.cc
  bal_export.cc
  bal_io.cc
  bundle_adjuster.cc
  camera.cc
  colmap_io.cc
  keyframe_tree.cc
  scale_anchor_manifold.cc
  map.cc
  map_adjuster.cc
  map_file.cc
  pose_cache.cc
  se3.cc
  sim3_ransac.cc
  text_io.cc
  synthetic_scene.cc
  trajectory_io.cc
)
add_library(rba::rba ALIAS rba)
target_include_directories(rba PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(rba PUBLIC Ceres::ceres Eigen3::Eigen glog::glog)
target_compile_features(rba PUBLIC cxx_std_17)

install(TARGETS rba EXPORT rbaTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/rba
  FILES_MATCHING PATTERN "*.h")
