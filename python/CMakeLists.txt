# pyrba, the Python module (pybind11), built when pybind11 and Python's headers are found
# (Debian: pybind11-dev, python3-dev; the test needs python3-numpy). RBA_BUILD_PYTHON=OFF
# leaves it out. The module is built for, and test/python runs it with, Debian's /usr/bin/python3
# (where apt puts numpy) unless -DPython3_EXECUTABLE names another interpreter: one found
# first on PATH (pyenv, a virtualenv) often has no numpy.
if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python interpreter for pyrba")
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
if(Python3_FOUND)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "pyrba: not built (needs pybind11 and Python 3's headers: "
                 "apt-get install pybind11-dev python3-dev)")
  return()
endif()
message(STATUS "pyrba: built for ${Python3_EXECUTABLE} (Python ${Python3_VERSION})")
# The static libraries go into a shared module, so they are compiled position-independent;
# without semantic interposition their code is as optimised as the default PIE objects'.
set_target_properties(rba rba_frontend PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(rba PRIVATE -fno-semantic-interposition)
target_compile_options(rba_frontend PRIVATE -fno-semantic-interposition)
pybind11_add_module(pyrba pyrba.cc)
target_link_libraries(pyrba PRIVATE rba::rba rba::frontend)
set(RBA_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} PARENT_SCOPE)
