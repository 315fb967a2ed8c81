#include "rms/grouped_jacobian.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <sunmatrix/sunmatrix_dense.h>

#include "rms/dense_lu.h"
#include "rms/serial_ops.h"

namespace ibrsim {

namespace {

// Greedy colouring: each column joins the first group none of whose columns shares a row with it.
std::vector<std::vector<int>> column_groups(const std::vector<std::vector<int>>& rows_of, int n) {
  std::vector<std::vector<int>> groups;
  std::vector<std::vector<bool>> used;  // rows taken, per group
  for (int j = 0; j < n; ++j) {
    std::size_t g = 0;
    for (; g < groups.size(); ++g) {
      bool free = true;
      for (int i : rows_of[j]) free = free && !used[g][i];
      if (free) break;
    }
    if (g == groups.size()) {
      groups.emplace_back();
      used.emplace_back(n, false);
    }
    groups[g].push_back(j);
    for (int i : rows_of[j]) used[g][i] = true;
  }
  return groups;
}

}  // namespace

GroupedDenseJacobian::GroupedDenseJacobian(const RmsModel& model, double rtol, double atol)
    : model_(&model), rtol_(rtol), atol_(atol) {
  rows_of_ = model.jacobian_pattern();
  groups_ = column_groups(rows_of_, model.size());
}

void GroupedDenseJacobian::attach(Ida& ida, IDALsJacFn jac_fn) {
  const int n = model_->size();
  mem_ = ida.mem;
  ida.a = check_ptr(SUNDenseMatrix(n, n, ida.ctx), "SUNDenseMatrix");
  use_compiled_dense_ops(ida.a);
  ida.ls = check_ptr(make_dense_lu_solver(n, ida.ctx), "make_dense_lu_solver");
  check_flag(IDASetLinearSolver(ida.mem, ida.ls, ida.a), "IDASetLinearSolver");
  check_flag(IDASetJacFn(ida.mem, jac_fn), "IDASetJacFn");
}

// J = ∂F/∂y + cj·∂F/∂y' from the partials, differenced afresh when needed.
int GroupedDenseJacobian::evaluate(double t, double cj, N_Vector yy, N_Vector ypv, N_Vector rr,
                                   SUNMatrix jac) {
  const auto n = static_cast<std::size_t>(rows_of_.size());
  if (reuse_.fresh_needed(mem_)) {
    if (!difference(t, cj, N_VGetArrayPointer(yy), N_VGetArrayPointer(ypv), N_VGetArrayPointer(rr)))
      return 1;  // recoverable
    reuse_.refreshed();
  }
  SUNMatZero(jac);
  for (std::size_t j = 0; j < n; ++j)
    for (int i : rows_of_[j]) SM_ELEMENT_D(jac, i, j) = dfdy_[j * n + i] + cj * dfdyp_[j * n + i];
  return 0;
}

// Finite differences over groups of structurally independent columns, one residual per group
// instead of one per column (Curtis-Powell-Reid): ∂F/∂y with y' held, then ∂F/∂y' with y held.
// Each column's increment is the one IDA's own difference quotient uses (idaLsDenseDQJac):
// max(√ε·max(|y_j|, |h·y'_j|), 1/ewt_j), signed like h·y'_j. False: a residual was not finite.
bool GroupedDenseJacobian::difference(double t, double cj, const double* y, const double* yp,
                                      const double* r0) {
  const auto n = static_cast<std::size_t>(rows_of_.size());
  double h = 0.0;
  IDAGetCurrentStep(mem_, &h);
  const double srur = std::sqrt(std::numeric_limits<double>::epsilon());
  y_.assign(y, y + n);
  yp_.assign(yp, yp + n);
  r_.resize(n);
  inc_.resize(n);
  dfdy_.assign(n * n, 0.0);
  dfdyp_.assign(n * n, 0.0);
  for (const auto& g : groups_) {
    for (int j : g) {
      double d = std::max(srur * std::max(std::fabs(y[j]), std::fabs(h * yp[j])),
                          rtol_ * std::fabs(y[j]) + atol_);
      if (h * yp[j] < 0.0) d = -d;
      d = (y[j] + d) - y[j];
      inc_[j] = d;
      y_[j] = y[j] + d;
    }
    if (!model_->residual(t, y_.data(), yp, r_.data())) return false;
    for (int j : g) {
      for (int i : rows_of_[j]) dfdy_[j * n + i] = (r_[i] - r0[i]) / inc_[j];
      y_[j] = y[j];
      inc_[j] = (yp[j] + cj * inc_[j]) - yp[j];
      yp_[j] = yp[j] + inc_[j];
    }
    if (!model_->residual(t, y, yp_.data(), r_.data())) return false;
    for (int j : g) {
      if (inc_[j] != 0.0)
        for (int i : rows_of_[j]) dfdyp_[j * n + i] = (r_[i] - r0[i]) / inc_[j];
      yp_[j] = yp[j];
    }
  }
  return true;
}

}  // namespace ibrsim
