# Programs that use the installed rba package as any other project would:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=/opt/rba && cmake --build build-examples
# solve_bal and build_map link the solver alone (rba::rba: Ceres, Eigen, glog, no OpenCV);
# track_frames links the frontend component (rba::frontend, OpenCV) and is left out with
# -DRBA_EXAMPLES_TRACKER=OFF. test/package/run.sh builds and runs them (ctest: package_examples).
cmake_minimum_required(VERSION 3.16)
project(rba_examples CXX)
set(CMAKE_CXX_STANDARD 17)

find_package(rba 0.1 REQUIRED)
add_executable(solve_bal solve_bal.cc)
target_link_libraries(solve_bal PRIVATE rba::rba)
add_executable(build_map build_map.cc)
target_link_libraries(build_map PRIVATE rba::rba)

option(RBA_EXAMPLES_TRACKER "Build track_frames (needs rba's frontend component: OpenCV)" ON)
if(RBA_EXAMPLES_TRACKER)
  find_package(rba 0.1 REQUIRED COMPONENTS frontend)
  add_executable(track_frames track_frames.cc)
  target_link_libraries(track_frames PRIVATE rba::frontend)
endif()
