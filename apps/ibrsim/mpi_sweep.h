// `mpirun -n N ibrsim sweep ...`: the sweep over MPI ranks (built when CMake finds MPI). Rank 0
// runs the sweep as on one machine (its threads, the one ordered table) and hands points to the
// other ranks from the same queue (dynamic balancing); they compute them and send their rows
// back. The table is the same as from one process. Only in the program `ibrsim-mpi`, which
// `ibrsim` becomes under an MPI launcher (mpi_launch.h).
#pragma once

#include <exception>
#include <functional>

namespace ibrsim {

// Runs `body` on every rank between MPI_Init and MPI_Finalize: `rank` and `size` of the world,
// and `remote` (rank 0: the other ranks as a SweepRemote) or `work` (the other ranks: the
// worker loop to call with the loaded sweep). An exception on any rank aborts the job
// (MPI_Abort) with the exit code `on_error` returns for it, so that no rank waits forever.
int run_mpi(int argc, char** argv, const std::function<int(int rank, int size)>& body,
            const std::function<int(const std::exception_ptr&)>& on_error);

class SweepRemote;
struct SweepSpec;
// Rank 0's view of the other ranks.
SweepRemote& mpi_remote();
// The loop of a rank other than 0: ask for a point, compute it, send the row, until told to
// stop.
void mpi_sweep_worker(const SweepSpec& spec);

}  // namespace ibrsim
