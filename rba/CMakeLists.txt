add_library(rba
  atomic_file.cc
  bal_export.cc
  bal_io.cc
  bundle_adjuster.cc
  camera.cc
  colmap_io.cc
  keyframe_tree.cc
  linear_solver_choice.cc
  scale_anchor_manifold.cc
  schur_minimizer.cc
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
# The sanitizer builds compile at -O1 (scripts/asan.sh), where Eigen's small fixed-size products
# stay out-of-line calls: the solver's two hot files at -O2 (still instrumented) take a quarter
# off the solver-bound tests' time under AddressSanitizer (RELIABILITY.md, "CI time").
if(RBA_SANITIZER)
  set_source_files_properties(bundle_adjuster.cc schur_minimizer.cc PROPERTIES COMPILE_OPTIONS -O2)
endif()
target_include_directories(rba PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${RBA_INSTALL_INCLUDEDIR}>)
target_link_libraries(rba PUBLIC Ceres::ceres Eigen3::Eigen glog::glog)
# The Schur minimiser's sparse path factors the reduced camera system with CHOLMOD (Debian's
# libsuitesparse-dev, which Ceres' SPARSE_SCHUR uses too), through Eigen's CholmodSupport.
find_path(RBA_CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(RBA_CHOLMOD_LIBRARY cholmod REQUIRED)
target_include_directories(rba PRIVATE ${RBA_CHOLMOD_INCLUDE_DIR})
target_link_libraries(rba PRIVATE ${RBA_CHOLMOD_LIBRARY})
target_compile_features(rba PUBLIC cxx_std_17)

# The solver's own export set: it needs Ceres, Eigen and glog, nothing of OpenCV.
rba_install_component(rba rba)
