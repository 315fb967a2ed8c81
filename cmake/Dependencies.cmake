# Every dependency comes from a Debian package (scripts/install-deps.sh); nothing is downloaded.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(tomlplusplus 3 REQUIRED)
find_package(CLI11 2 REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(SUNDIALS 6 REQUIRED)
# SuiteSparse KLU (EMT conductance matrices), through Eigen's KLUSupport.
find_path(KLU_INCLUDE_DIR klu.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(KLU_LIBRARY klu REQUIRED)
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
