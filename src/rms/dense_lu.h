// A SUNDIALS direct linear solver for IDA's small dense Newton matrices (a dozen variables per
// converter), factorised with Eigen's partial-pivoting LU. Measured on the paper's Case 1:
// SUNDIALS' own dense solver (SUNDlsMat_denseGETRS, column loops through pointer arrays) took
// 12 % of the run; this one takes about a third of that (docs/ARCHITECTURE.md).
#pragma once

#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>

namespace ibrsim {

// Creates the solver for n×n SUNDenseMatrix systems. Free with SUNLinSolFree.
SUNLinearSolver make_dense_lu_solver(int n, SUNContext ctx);

}  // namespace ibrsim
