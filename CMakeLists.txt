cmake_minimum_required(VERSION 3.22)
project(ibrsim VERSION 0.1.0 LANGUAGES CXX)

option(IBRSIM_BUILD_TESTS "Build the tests" ON)
option(IBRSIM_BUILD_BENCH "Build the benchmarks" OFF)
option(IBRSIM_WERROR "Treat warnings as errors" OFF)
option(IBRSIM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(IBRSIM_BUILD_PYTHON "Build the Python package (pybind11)" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(Warnings)
include(Sanitizers)
include(Fuzz)
include(Dependencies)

add_subdirectory(src)
add_subdirectory(apps/ibrsim)
# Debian's /usr/bin/python3 has numpy, matplotlib and pytest (the python3 first on PATH may not).
if(EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python for the package and its tests")
endif()
# The extension is loaded into an uninstrumented interpreter: not with the sanitizers.
if(IBRSIM_BUILD_PYTHON AND NOT IBRSIM_SANITIZE)
  add_subdirectory(python)
endif()

if(IBRSIM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(IBRSIM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
# The libFuzzer programs (IBRSIM_FUZZ, cmake/Fuzz.cmake); the normal build gets tests/fuzz's
# regression test through tests/.
if(IBRSIM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
