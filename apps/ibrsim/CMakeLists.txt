add_executable(ibrsim main.cc)
target_link_libraries(ibrsim PRIVATE ibrsim_lib CLI11::CLI11)
ibrsim_set_warnings(ibrsim)

# `mpirun -n N ibrsim sweep ...` (mpi_sweep.h) when CMake finds MPI (cmake/Dependencies.cmake).
if(MPI_CXX_FOUND)
  target_sources(ibrsim PRIVATE mpi_sweep.cc)
  target_compile_definitions(ibrsim PRIVATE IBRSIM_HAVE_MPI=1)
  target_link_libraries(ibrsim PRIVATE MPI::MPI_CXX)
  message(STATUS "ibrsim: sweep over MPI (${MPI_CXX_LIBRARIES})")
else()
  message(STATUS "ibrsim: MPI not found, `ibrsim sweep` runs on one machine only")
endif()
