# The frontend: images to measurements (detection, tracking, initialisation, dataset readers).
# The only module that uses OpenCV. It depends on rba, never on split_map.
add_library(rba_frontend
  feature_detector.cc
)
add_library(rba::frontend ALIAS rba_frontend)
target_include_directories(rba_frontend PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(rba_frontend PUBLIC rba::rba ${OpenCV_LIBS})
target_include_directories(rba_frontend SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
