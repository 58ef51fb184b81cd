cmake_minimum_required(VERSION 3.16)
project(rba VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Ceres templates compile slowly: reuse objects across clean builds when ccache exists.
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

option(RBA_BUILD_TESTS "Build the tests" ON)
option(RBA_BUILD_TOOLS "Build the command-line tools" ON)
option(RBA_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(RBA_BUILD_PYTHON "Build the Python module pyrba when pybind11 is found" ON)
# scripts/fuzz.sh builds the parsers' libFuzzer targets (clang only) with RBA_BUILD_FUZZERS=ON.
option(RBA_BUILD_FUZZERS "Build the libFuzzer targets (needs clang)" OFF)
# scripts/tsan.sh builds the threaded tests with RBA_SANITIZER=thread, scripts/asan.sh every test
# with RBA_SANITIZER=address (AddressSanitizer and UndefinedBehaviorSanitizer together).
set(RBA_SANITIZER "" CACHE STRING "Instrument with a sanitizer: empty, thread or address")
set(RBA_SANITIZER_FLAGS "")
if(RBA_SANITIZER)
  if(RBA_SANITIZER STREQUAL "address")
    # Every UBSan check but vptr (the dynamic type of each polymorphic object used): it was a
    # fifth of the instrumented build's compile time (RELIABILITY.md, "CI time").
    set(RBA_SANITIZER_FLAGS -fsanitize=address,undefined -fno-sanitize=vptr
        -fno-sanitize-recover=undefined)
  elseif(RBA_SANITIZER STREQUAL "thread")
    set(RBA_SANITIZER_FLAGS -fsanitize=thread)
  else()
    message(FATAL_ERROR "RBA_SANITIZER must be empty, thread or address, got '${RBA_SANITIZER}'")
  endif()
  add_compile_options(${RBA_SANITIZER_FLAGS} -fno-omit-frame-pointer -g)
  add_link_options(${RBA_SANITIZER_FLAGS})
endif()
# CI builds with RBA_WERROR=ON: a warning fails the build.
option(RBA_WERROR "Treat warnings as errors" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(glog REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d flann calib3d video videoio)

# Warnings on; never -march=native (Debian's Ceres is built for the generic x86-64 ABI).
add_compile_options(-Wall -Wextra)
if(RBA_WERROR)
  add_compile_options(-Werror)
endif()

include(GNUInstallDirs)
include(cmake/RbaInstall.cmake)
add_subdirectory(rba)
add_subdirectory(frontend)
add_subdirectory(split_map)
if(RBA_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(RBA_BUILD_TOOLS)
  find_package(gflags REQUIRED)
  add_subdirectory(tools)
endif()
if(RBA_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(test)
endif()
if(RBA_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(benchmarks)
endif()
if(RBA_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RBA_BUILD_FUZZERS needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  add_subdirectory(fuzz)
endif()

# The package's configuration: find_package(rba) then link rba::rba; the components' export
# sets are installed beside it by rba_install_component (cmake/RbaInstall.cmake).
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/rbaConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/rbaConfig.cmake
  INSTALL_DESTINATION ${RBA_INSTALL_CMAKEDIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/rbaConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/rbaConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/rbaConfigVersion.cmake
  DESTINATION ${RBA_INSTALL_CMAKEDIR})
