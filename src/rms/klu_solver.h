// A SUNDIALS direct linear solver for IDA's sparse Newton matrices (a SUNSparseMatrix in CSC
// form) with SuiteSparse KLU: the symbolic analysis once (the engine's structure is fixed for a
// run, rms/sparse_jacobian.h), a full numeric factorisation at the first setup and whenever
// asked, and KLU's cheaper refactorisation (the same pivots) at every other setup, replaced by a
// full one when its reciprocal condition estimate falls below 1e-13.
#pragma once

#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>

namespace ibrsim {

// Creates the solver (for the SUNSparseMatrix it is set up with). Free with SUNLinSolFree.
SUNLinearSolver make_klu_solver(SUNContext ctx);
// The next setup factorises afresh, choosing new pivots (after a topology or mode change).
void klu_solver_refresh(SUNLinearSolver s);
// Counts for the benchmarks: full factorisations and refactorisations so far.
long klu_solver_factorizations(SUNLinearSolver s);
long klu_solver_refactorizations(SUNLinearSolver s);

}  // namespace ibrsim
