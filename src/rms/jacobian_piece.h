// What the RMS engine sees of its linear-solver piece (the Newton matrix of IDA and how it is
// factorised): GroupedDenseJacobian for the ports' formulation, SparseBusJacobian for the buses'.
#pragma once

#include <ida/ida.h>
#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nvector.h>

#include "rms/ida_handle.h"

namespace ibrsim {

// How many of IDA's matrix requests in a row reuse the partials (docs/ARCHITECTURE.md): 5 cuts
// case118's instructions by 14 % and Case 4's by 5 %; 10 or more start to cost Case 1 Newton
// failures and steps. δ_c stays within 0.01° of the tight solution.
inline constexpr int kJacobianReuses = 5;

// When a piece differences its partials ∂F/∂y, ∂F/∂y' afresh, both pieces alike: IDA asks for a
// new matrix J = ∂F/∂y + c_j·∂F/∂y' whenever c_j (its step and order) has moved by a quarter,
// and most such requests can reuse the partials with the new c_j (a modified Newton iteration,
// whose convergence test keeps the accuracy); afresh after a (re)start, after a Newton
// convergence failure, and after kJacobianReuses reuses.
class PartialsReuse {
 public:
  void invalidate() { fresh_ = true; }
  // At a matrix request: true when the partials must be differenced now (then refreshed() once
  // they are); false when this request reuses them.
  bool fresh_needed(void* ida_mem) {
    long conv_fails = 0;
    IDAGetNumNonlinSolvConvFails(ida_mem, &conv_fails);
    if (conv_fails != conv_fails_ || reuses_ >= kJacobianReuses) fresh_ = true;
    conv_fails_ = conv_fails;
    if (!fresh_) ++reuses_;
    return fresh_;
  }
  void refreshed() {
    fresh_ = false;
    reuses_ = 0;
  }

 private:
  bool fresh_ = true;
  int reuses_ = 0;
  long conv_fails_ = 0;
};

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
