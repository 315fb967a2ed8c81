// MPI without loading it in every process: `ibrsim` is built without MPI, and a sweep started
// by an MPI launcher (`mpirun -n N ibrsim sweep ...`) replaces the process with the program
// `ibrsim-mpi` beside it (the same commands, with the MPI sweep of mpi_sweep.h), keeping the
// arguments and the launcher's environment. OpenMPI's libraries cost every process that loaded
// them a few milliseconds at start-up (docs/PERFORMANCE.md).
#pragma once

#include <string>

namespace ibrsim {

// True when this process was started by an MPI launcher with more than one rank (OpenMPI,
// MPICH or Slurm's PMI environment).
bool launched_by_mpi();

// Replaces this process with `program` (a file name) from the directory of the running
// executable, with the same argv. Returns only when that failed, with the reason.
std::string exec_beside_self(const char* program, char** argv);

}  // namespace ibrsim
