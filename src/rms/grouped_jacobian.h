// The RMS engine's linear-solver piece: IDA's Newton matrix J = ∂F/∂y + c_j·∂F/∂y' of the
// RmsModel DAE as a dense matrix by grouped differences of the model's residual, factorised by
// our dense LU (rms/dense_lu.h). The engine (rms_engine.cc) sees it through attach(),
// invalidate() and evaluate(), and it sees of the model only RmsModel::residual and
// jacobian_pattern(): another formulation (a sparse matrix and KLU for thousands of buses) is
// another such piece.
#pragma once

#include <vector>

#include <ida/ida.h>
#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nvector.h>

#include "rms/ida_handle.h"
#include "rms/jacobian_piece.h"
#include "rms/rms_model.h"

namespace ibrsim {

class GroupedDenseJacobian final : public JacobianPiece {
 public:
  GroupedDenseJacobian(const RmsModel& model, double rtol, double atol);
  void attach(Ida& ida, IDALsJacFn jac_fn) override;
  void invalidate() override { reuse_.invalidate(); }
  int evaluate(double t, double cj, N_Vector y, N_Vector yp, N_Vector r, SUNMatrix jac) override;

 private:
  bool difference(double t, double cj, const double* y, const double* yp, const double* r0);

  const RmsModel* model_;
  void* mem_ = nullptr;
  double rtol_ = 0.0, atol_ = 0.0;
  std::vector<std::vector<int>> rows_of_;  // structural pattern, per column
  std::vector<std::vector<int>> groups_;   // columns that share no row
  std::vector<double> y_, yp_, r_, inc_;   // scratch of difference()
  // The partials ∂F/∂y and ∂F/∂y' (column-major, the pattern's entries) of the last fresh
  // evaluation, reused as PartialsReuse says.
  std::vector<double> dfdy_, dfdyp_;
  PartialsReuse reuse_;
};

}  // namespace ibrsim
