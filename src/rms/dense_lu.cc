#include "rms/dense_lu.h"

#include <cmath>

#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <Eigen/Dense>

namespace ibrsim {

namespace {

struct Content {
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  Eigen::MatrixXd a;
  sunindextype last_flag = 0;
};

Content* content(SUNLinearSolver s) {
  return static_cast<Content*>(s->content);
}

SUNLinearSolver_Type get_type(SUNLinearSolver) {
  return SUNLINEARSOLVER_DIRECT;
}
SUNLinearSolver_ID get_id(SUNLinearSolver) {
  return SUNLINEARSOLVER_CUSTOM;
}
int initialize(SUNLinearSolver s) {
  content(s)->last_flag = SUNLS_SUCCESS;
  return SUNLS_SUCCESS;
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

sunindextype last_flag(SUNLinearSolver s) {
  return content(s)->last_flag;
}

int free_solver(SUNLinearSolver s) {
  if (s == nullptr) return SUNLS_SUCCESS;
  delete content(s);
  s->content = nullptr;
  SUNLinSolFreeEmpty(s);
  return SUNLS_SUCCESS;
}

}  // namespace

SUNLinearSolver make_dense_lu_solver(int n, SUNContext ctx) {
  SUNLinearSolver s = SUNLinSolNewEmpty(ctx);
  if (s == nullptr) return nullptr;
  s->ops->gettype = get_type;
  s->ops->getid = get_id;
  s->ops->initialize = initialize;
  s->ops->setup = setup;
  s->ops->solve = solve;
  s->ops->lastflag = last_flag;
  s->ops->free = free_solver;
  auto* c = new Content;
  c->a.resize(n, n);
  c->lu = Eigen::PartialPivLU<Eigen::MatrixXd>(n);
  s->content = c;
  return s;
}

}  // namespace ibrsim
