# Installation of the package, one export set per component, so that a consumer pays only for
# what it links: rba::rba (the solver) needs Ceres, Eigen and glog; rba::frontend adds OpenCV;
# rba::split_map adds Threads. cmake/rbaConfig.cmake.in finds them per requested component.
#
# Headers go under include/rba/<module>/ and the installed include directory is include/rba,
# so a consumer writes the same includes as this tree: #include "rba/map.h",
# #include "frontend/slam_system.h".
set(RBA_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/rba)
set(RBA_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/rba)

# rba_install_component(TARGET COMPONENT): installs TARGET (exported as rba::<EXPORT_NAME>) in
# the export set of COMPONENT (file rba_<COMPONENT>_targets.cmake) and the headers of the
# calling directory under include/rba/<that directory's name>/.
function(rba_install_component target component)
  install(TARGETS ${target} EXPORT rba_${component}_targets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  get_filename_component(module ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${RBA_INSTALL_INCLUDEDIR}/${module}
    FILES_MATCHING PATTERN "*.h")
  install(EXPORT rba_${component}_targets NAMESPACE rba:: FILE rba_${component}_targets.cmake
    DESTINATION ${RBA_INSTALL_CMAKEDIR})
endfunction()
