cmake_minimum_required(VERSION 3.16)
project(consumer CXX)
# Built by test/package/run.sh against an installed rba, never as part of this tree.
set(CMAKE_CXX_STANDARD 17)
find_package(rba REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE rba::rba)

add_executable(frontend_consumer frontend_main.cc)
target_link_libraries(frontend_consumer PRIVATE rba::frontend)
