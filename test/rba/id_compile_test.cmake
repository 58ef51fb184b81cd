# Checks that the ids of rba/id.h do not convert into each other: compiles
# test/rba/id_compile_test.cc (-fsyntax-only) once per case with the compiler and the rba
# target's include directories, and fails unless the correct calls compile (without a warning)
# and each mistake fails with a diagnostic naming the ids' types.
#   cmake -DCXX=... -DFLAGS_FILE=... -DSOURCE=... -P id_compile_test.cmake
foreach(var CXX FLAGS_FILE SOURCE)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "id_compile_test.cmake: ${var} is not set")
  endif()
endforeach()

function(compile case result_var output_var)
  execute_process(COMMAND ${CXX} @${FLAGS_FILE} -std=c++17 -fsyntax-only ${ARGN}
                          -DRBA_CASE_${case} ${SOURCE}
                  RESULT_VARIABLE result OUTPUT_VARIABLE output ERROR_VARIABLE output)
  set(${result_var} ${result} PARENT_SCOPE)
  set(${output_var} "${output}" PARENT_SCOPE)
endfunction()

compile(CORRECT result output -Wall -Wextra -Werror)
if(NOT result EQUAL 0 OR NOT output STREQUAL "")
  message(FATAL_ERROR "the correct calls did not compile cleanly (exit ${result}):\n${output}")
endif()
message(STATUS "CORRECT: compiles")

foreach(case SWAPPED LANDMARK_AS_KEYFRAME LANDMARK_AS_REFERENCE ASSIGNED COMPARED)
  compile(${case} result output)
  if(result EQUAL 0)
    message(FATAL_ERROR "${case}: compiled, but ids of two kinds must not convert into each other")
  endif()
  # Failed for the right reason: a diagnostic that names the ids (gcc and clang both print the
  # aliases' class, Id<rba::LandmarkTag>), not a missing header or flag.
  if(NOT output MATCHES "error" OR NOT output MATCHES "LandmarkTag")
    message(FATAL_ERROR "${case}: failed, but not on the ids' types:\n${output}")
  endif()
  message(STATUS "${case}: refused")
endforeach()
