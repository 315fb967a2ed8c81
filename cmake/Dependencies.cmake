# Every dependency comes from a Debian package (scripts/install-deps.sh); nothing is downloaded.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(tomlplusplus 3 REQUIRED)
find_package(CLI11 2 REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(SUNDIALS 6 REQUIRED)
# SuiteSparse KLU (EMT conductance matrices), through Eigen's KLUSupport.
find_path(KLU_INCLUDE_DIR klu.h PATH_SUFFIXES suitesparse REQUIRED)
# Spectra (libspectra-dev, header-only): the small-signal study's shift-and-invert eigenvalues.
find_path(SPECTRA_INCLUDE_DIR Spectra/GenEigsComplexShiftSolver.h REQUIRED)
# Static archives where Debian ships them: a process then loads and relocates far fewer shared
# objects at start (docs/PERFORMANCE.md). SUNDIALS's are position-independent and go into the
# Python extension too; SuiteSparse's libsuitesparseconfig.a is not, so KLU is static in
# programs only (a generator expression on the consuming target's type) and shared elsewhere.
option(IBRSIM_STATIC_DEPS "Link SUNDIALS and KLU statically, fmt and toml++ header-only" ON)
if(IBRSIM_STATIC_DEPS)
  set(KLU_LIBRARY "")
  foreach(part klu amd colamd btf suitesparseconfig)
    find_library(_ibrsim_${part}_a NAMES lib${part}.a)
    find_library(_ibrsim_${part}_so NAMES ${part})
    if(NOT _ibrsim_${part}_a OR NOT _ibrsim_${part}_so)
      message(FATAL_ERROR "IBRSIM_STATIC_DEPS: lib${part} (.a and .so) not found "
                          "(libsuitesparse-dev), or configure with -DIBRSIM_STATIC_DEPS=OFF")
    endif()
    list(APPEND KLU_LIBRARY
         "$<IF:$<STREQUAL:$<TARGET_PROPERTY:TYPE>,EXECUTABLE>,${_ibrsim_${part}_a},${_ibrsim_${part}_so}>")
  endforeach()
  set(IBRSIM_SUNDIALS_KIND static)
  set(IBRSIM_FMT fmt::fmt-header-only)
else()
  find_library(KLU_LIBRARY klu REQUIRED)
  set(IBRSIM_SUNDIALS_KIND shared)
  set(IBRSIM_FMT fmt::fmt)
endif()
find_package(Threads REQUIRED)
if(IBRSIM_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(IBRSIM_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()
# Optional: the sweep over MPI ranks (apps/ibrsim/mpi_sweep.h; Debian's libopenmpi-dev) and its
# test (tests/mpi) when mpiexec is there too.
option(IBRSIM_MPI "Build the sweep over MPI when MPI is found" ON)
if(IBRSIM_MPI)
  find_package(MPI COMPONENTS CXX QUIET)
endif()
# Optional: the HDF5 copy of a sweep's table (io/hdf5_table.h; Debian: libhdf5-dev).
# (FindHDF5 test-compiles C.)
enable_language(C)
find_package(HDF5 COMPONENTS C QUIET)
