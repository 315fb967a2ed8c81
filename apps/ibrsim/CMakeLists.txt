add_executable(ibrsim main.cc mpi_launch.cc)
target_link_libraries(ibrsim PRIVATE ibrsim_lib CLI11::CLI11)
ibrsim_set_warnings(ibrsim)
if(IBRSIM_STATIC_DEPS AND NOT IBRSIM_SANITIZE)
  # The C++ runtime inside the program: only libc and libm are left to load and relocate at
  # start (docs/PERFORMANCE.md). The HDF5 plugin keeps its own (a C entry point, no C++ types
  # cross it).
  # Not position-independent: no relocation of the program's own vtables and tables at start.
  target_link_options(ibrsim PRIVATE -static-libstdc++ -static-libgcc -no-pie)
endif()
if(TARGET ibrsim_hdf5)
  add_dependencies(ibrsim ibrsim_hdf5)  # opened at run time (io/hdf5_table.h)
endif()

# `mpirun -n N ibrsim sweep ...` (mpi_sweep.h) when CMake finds MPI (cmake/Dependencies.cmake):
# the same program with the MPI sweep, `ibrsim-mpi`, which `ibrsim` becomes under an MPI
# launcher (mpi_launch.h), so that no other process loads OpenMPI.
if(MPI_CXX_FOUND)
  add_executable(ibrsim-mpi main.cc mpi_launch.cc mpi_sweep.cc)
  target_link_libraries(ibrsim-mpi PRIVATE ibrsim_lib CLI11::CLI11 MPI::MPI_CXX)
  target_compile_definitions(ibrsim-mpi PRIVATE IBRSIM_HAVE_MPI=1)
  ibrsim_set_warnings(ibrsim-mpi)
  target_compile_definitions(ibrsim PRIVATE IBRSIM_MPI_PROGRAM="ibrsim-mpi")
  add_dependencies(ibrsim ibrsim-mpi)
  if(TARGET ibrsim_hdf5)
    add_dependencies(ibrsim-mpi ibrsim_hdf5)
  endif()
  message(STATUS "ibrsim: sweep over MPI (${MPI_CXX_LIBRARIES})")
else()
  message(STATUS "ibrsim: MPI not found, `ibrsim sweep` runs on one machine only")
endif()
