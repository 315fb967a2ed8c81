#include "rms/dense_lu.h"

#include <cmath>

#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <Eigen/Dense>

#include "rms/direct_solver.h"

namespace ibrsim {

namespace {

struct Content {
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  Eigen::MatrixXd a;
  sunindextype last_flag = 0;
};

Content* content(SUNLinearSolver s) {
  return solver_content<Content>(s);
}

int setup(SUNLinearSolver s, SUNMatrix a) {
  Content& c = *content(s);
  const auto n = static_cast<Eigen::Index>(SUNDenseMatrix_Rows(a));
  c.a = Eigen::Map<const Eigen::MatrixXd>(SUNDenseMatrix_Data(a), n, n);  // column-major both
  c.lu.compute(c.a);
  // A zero pivot: IDA treats a positive flag as recoverable and retries with a smaller step.
  const auto& lu = c.lu.matrixLU();
  for (Eigen::Index k = 0; k < n; ++k) {
    if (!(std::fabs(lu(k, k)) > 0.0)) {
      c.last_flag = k + 1;
      return SUNLS_LUFACT_FAIL;
    }
  }
  c.last_flag = SUNLS_SUCCESS;
  return SUNLS_SUCCESS;
}

int solve(SUNLinearSolver s, SUNMatrix, N_Vector x, N_Vector b, sunrealtype) {
  Content& c = *content(s);
  const auto n = c.a.rows();
  Eigen::Map<Eigen::VectorXd> xv(N_VGetArrayPointer(x), n);
  xv = c.lu.solve(Eigen::Map<const Eigen::VectorXd>(N_VGetArrayPointer(b), n));
  c.last_flag = SUNLS_SUCCESS;
  return SUNLS_SUCCESS;
}

}  // namespace

SUNLinearSolver make_dense_lu_solver(int n, SUNContext ctx) {
  auto* c = new Content;
  c->a.resize(n, n);
  c->lu = Eigen::PartialPivLU<Eigen::MatrixXd>(n);
  return make_direct_solver(ctx, c, setup, solve);
}

}  // namespace ibrsim
