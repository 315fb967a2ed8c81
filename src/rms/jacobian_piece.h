// What the RMS engine sees of its linear-solver piece (the Newton matrix of IDA and how it is
// factorised): GroupedDenseJacobian for the ports' formulation, SparseBusJacobian for the buses'.
#pragma once

#include <ida/ida.h>
#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nvector.h>

#include "rms/ida_handle.h"

namespace ibrsim {

class JacobianPiece {
 public:
  virtual ~JacobianPiece() = default;
  // Creates the matrix and the solver (owned by `ida`) and makes them IDA's linear solver, with
  // `jac_fn` as its Jacobian function (a function of IDA's user data that calls evaluate()).
  virtual void attach(Ida& ida, IDALsJacFn jac_fn) = 0;
  // The next matrix request differences the model afresh: after a restart, the modes or the
  // topology may have changed the partials.
  virtual void invalidate() = 0;
  // IDA's matrix request: J = ∂F/∂y + cj·∂F/∂y' at (t, y, y'), whose residual is r. Returns 0,
  // or 1 (a recoverable failure: IDA cuts its step) when a residual is not finite.
  virtual int evaluate(double t, double cj, N_Vector y, N_Vector yp, N_Vector r, SUNMatrix jac) = 0;
};

}  // namespace ibrsim
