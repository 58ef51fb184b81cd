# Configured, not built, by run.sh against the installed package, with OpenCV hidden
# (CMAKE_DISABLE_FIND_PACKAGE_OpenCV=ON): the solver and split_map need no OpenCV, and each
# component brings its own targets and no others.
cmake_minimum_required(VERSION 3.16)
project(rba_package_check CXX)

find_package(rba REQUIRED)
if(NOT TARGET rba::rba OR TARGET rba::frontend OR TARGET rba::split_map)
  message(FATAL_ERROR "find_package(rba) must define rba::rba and no component's target")
endif()
find_package(rba REQUIRED COMPONENTS split_map)
if(NOT TARGET rba::split_map OR TARGET rba::frontend)
  message(FATAL_ERROR "COMPONENTS split_map must define rba::split_map and not rba::frontend")
endif()
# Optional and missing its dependency: the package is found, the component is not.
find_package(rba OPTIONAL_COMPONENTS frontend)
if(NOT rba_FOUND OR rba_frontend_FOUND OR TARGET rba::frontend)
  message(FATAL_ERROR "without OpenCV, an optional frontend must be reported as not found")
endif()
find_package(rba QUIET COMPONENTS no_such_component)
if(rba_FOUND)
  message(FATAL_ERROR "a component that does not exist must fail the search")
endif()
message(STATUS "rba package check passed")
