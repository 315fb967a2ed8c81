#include "rms/sparse_jacobian.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <sunmatrix/sunmatrix_sparse.h>
#include <Eigen/KLUSupport>
#include <Eigen/Sparse>

#include "core/error.h"
#include "rms/klu_solver.h"

namespace ibrsim {

namespace {

// IDA's own difference increment (idaLsDenseDQJac): max(√ε·max(|y|, |h·y'|), 1/ewt), signed
// like h·y'.
double increment(double y, double yp, double h, double rtol, double atol) {
  static const double srur = std::sqrt(std::numeric_limits<double>::epsilon());
  double d = std::max(srur * std::max(std::fabs(y), std::fabs(h * yp)), rtol * std::fabs(y) + atol);
  if (h * yp < 0.0) d = -d;
  return (y + d) - y;
}

bool finite(Complex z) {
  return std::isfinite(z.real()) && std::isfinite(z.imag());
}

}  // namespace

SparseBusJacobian::SparseBusJacobian(const RmsModel& model, const BusRows& rows, double rtol,
                                     double atol)
    : model_(&model), rows_(&rows), rtol_(rtol), atol_(atol) {
  const std::vector<std::vector<int>> rows_of = model.jacobian_pattern();
  colptr_.assign(1, 0);
  for (const auto& col : rows_of) {
    row_.insert(row_.end(), col.begin(), col.end());
    colptr_.push_back(static_cast<sunindextype>(row_.size()));
  }
  const BusNetwork& net = rows.network();
  y_pos_.resize(net.size());
  for (std::size_t b = 0; b < net.size(); ++b)
    for (std::size_t j : net.neighbours(b)) {
      const int rb = static_cast<int>(2 * b), cj = static_cast<int>(2 * j);
      for (int dr = 0; dr < 2; ++dr)
        for (int dc = 0; dc < 2; ++dc) y_pos_[b].push_back(position(rb + dr, cj + dc));
    }
  const auto& all = model.devices().all;
  columns_.resize(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) {
    const RmsPattern pat = all[i]->rms_pattern();
    const int o = model.device_offset(i);
    const int m = all[i]->rms_size();
    const int b = static_cast<int>(rows.node_of_device(i));
    for (int k = 0; k < m + 2; ++k) {
      Column c;
      const int local = k < m ? k : k == m ? kBusVoltageRe : kBusVoltageIm;
      c.col = k < m ? o + k : 2 * b + (k - m);
      for (const auto& [row, col] : pat.entries)
        if (col == local) c.rows.emplace_back(row, position(o + row, c.col));
      const bool injects =
          k >= m || std::find(pat.injection.begin(), pat.injection.end(), k) != pat.injection.end();
      if (injects) {
        c.bus_re = position(2 * b, c.col);
        c.bus_im = position(2 * b + 1, c.col);
      }
      columns_[i].push_back(std::move(c));
    }
  }
  dfdy_.assign(row_.size(), 0.0);
  dfdyp_.assign(row_.size(), 0.0);
}

long SparseBusJacobian::position(int row, int col) const {
  const auto first = row_.begin() + colptr_[static_cast<std::size_t>(col)];
  const auto last = row_.begin() + colptr_[static_cast<std::size_t>(col) + 1];
  const auto it = std::lower_bound(first, last, static_cast<sunindextype>(row));
  IBRSIM_CHECK(it != last && *it == row, "an entry outside the model's Jacobian pattern");
  return static_cast<long>(it - row_.begin());
}

void SparseBusJacobian::attach(Ida& ida, IDALsJacFn jac_fn) {
  const auto n = static_cast<sunindextype>(model_->size());
  mem_ = ida.mem;
  ida.a = check_ptr(SUNSparseMatrix(n, n, static_cast<sunindextype>(row_.size()), CSC_MAT, ida.ctx),
                    "SUNSparseMatrix");
  ida.ls = check_ptr(make_klu_solver(ida.ctx), "make_klu_solver");
  ls_ = ida.ls;
  check_flag(IDASetLinearSolver(ida.mem, ida.ls, ida.a), "IDASetLinearSolver");
  check_flag(IDASetJacFn(ida.mem, jac_fn), "IDASetJacFn");
}

void SparseBusJacobian::invalidate() {
  reuse_.invalidate();
  if (ls_) klu_solver_refresh(ls_);
}

long SparseBusJacobian::full_factorizations() const {
  return ls_ ? klu_solver_factorizations(ls_) : 0;
}
long SparseBusJacobian::refactorizations() const {
  return ls_ ? klu_solver_refactorizations(ls_) : 0;
}

bool SparseBusJacobian::partials(double t, double h, double cj, const double* y, const double* yp) {
  std::fill(dfdy_.begin(), dfdy_.end(), 0.0);
  std::fill(dfdyp_.begin(), dfdyp_.end(), 0.0);
  // The bus rows' voltage part: Y (a fixed bus: the identity).
  const BusTopology& top = rows_->topology();
  const BusNetwork& net = rows_->network();
  for (std::size_t b = 0; b < net.size(); ++b) {
    const std::vector<std::size_t>& nb = net.neighbours(b);
    const std::vector<long>& pos = y_pos_[b];
    if (top.fixed[b]) {
      const auto k =
          static_cast<std::size_t>(std::lower_bound(nb.begin(), nb.end(), b) - nb.begin());
      dfdy_[static_cast<std::size_t>(pos[4 * k])] = 1.0;
      dfdy_[static_cast<std::size_t>(pos[4 * k + 3])] = 1.0;
      continue;
    }
    std::size_t k = 0;
    for (Eigen::SparseMatrix<Complex, Eigen::RowMajor>::InnerIterator e(
             top.y, static_cast<Eigen::Index>(b));
         e; ++e) {
      while (nb[k] != static_cast<std::size_t>(e.col())) ++k;  // Y's pattern ⊂ the neighbours
      const double g = top.row_scale[b] * e.value().real(),
                   bb = top.row_scale[b] * e.value().imag();
      dfdy_[static_cast<std::size_t>(pos[4 * k])] += g;
      dfdy_[static_cast<std::size_t>(pos[4 * k + 1])] += -bb;
      dfdy_[static_cast<std::size_t>(pos[4 * k + 2])] += bb;
      dfdy_[static_cast<std::size_t>(pos[4 * k + 3])] += g;
    }
  }
  // Each device by differences of itself.
  const auto& all = model_->devices().all;
  for (std::size_t i = 0; i < all.size(); ++i) {
    const Device& d = *all[i];
    const int o = model_->device_offset(i);
    const int m = d.rms_size();
    const std::size_t b = rows_->node_of_device(i);
    const bool fixed = top.fixed[b];
    const Complex v0(y[2 * b], y[2 * b + 1]);
    yl_.assign(y + o, y + o + m);
    ypl_.assign(yp + o, yp + o + m);
    r0_.resize(static_cast<std::size_t>(m));
    r1_.resize(static_cast<std::size_t>(m));
    const Complex i0 = d.rms_residual(t, v0, yl_.data(), ypl_.data(), r0_.data());
    if (!finite(i0)) return false;
    for (int k = 0; k < m + 2; ++k) {
      const Column& c = columns_[i][static_cast<std::size_t>(k)];
      const double inc = increment(y[c.col], yp[c.col], h, rtol_, atol_);
      Complex v = v0;
      if (k < m)
        yl_[static_cast<std::size_t>(k)] += inc;
      else
        v += k == m ? Complex(inc, 0.0) : Complex(0.0, inc);
      const Complex i1 = d.rms_residual(t, v, yl_.data(), ypl_.data(), r1_.data());
      if (!finite(i1)) return false;
      if (k < m) yl_[static_cast<std::size_t>(k)] = y[c.col];
      for (const auto& [row, pos] : c.rows)
        dfdy_[static_cast<std::size_t>(pos)] =
            (r1_[static_cast<std::size_t>(row)] - r0_[static_cast<std::size_t>(row)]) / inc;
      if (c.bus_re >= 0 && !fixed) {
        const Complex di = (i1 - i0) * (top.row_scale[b] / inc);
        dfdy_[static_cast<std::size_t>(c.bus_re)] -= di.real();
        dfdy_[static_cast<std::size_t>(c.bus_im)] -= di.imag();
      }
      if (k >= m || cj == 0.0) continue;
      // ∂F/∂y' of the variable, with y held.
      const double incp = (yp[c.col] + cj * inc) - yp[c.col];
      if (incp == 0.0) continue;
      ypl_[static_cast<std::size_t>(k)] += incp;
      d.rms_residual(t, v0, yl_.data(), ypl_.data(), r1_.data());
      ypl_[static_cast<std::size_t>(k)] = yp[c.col];
      for (const auto& [row, pos] : c.rows)
        dfdyp_[static_cast<std::size_t>(pos)] =
            (r1_[static_cast<std::size_t>(row)] - r0_[static_cast<std::size_t>(row)]) / incp;
    }
  }
  for (std::size_t k = 0; k < dfdy_.size(); ++k)
    if (!std::isfinite(dfdy_[k]) || !std::isfinite(dfdyp_[k])) return false;
  return true;
}

int SparseBusJacobian::evaluate(double t, double cj, N_Vector yy, N_Vector ypv, N_Vector,
                                SUNMatrix jac) {
  if (reuse_.fresh_needed(mem_)) {
    double h = 0.0;
    IDAGetCurrentStep(mem_, &h);
    if (!partials(t, h, cj, N_VGetArrayPointer(yy), N_VGetArrayPointer(ypv))) return 1;
    reuse_.refreshed();
  }
  std::copy(colptr_.begin(), colptr_.end(), SUNSparseMatrix_IndexPointers(jac));
  std::copy(row_.begin(), row_.end(), SUNSparseMatrix_IndexValues(jac));
  double* data = SUNSparseMatrix_Data(jac);
  for (std::size_t k = 0; k < row_.size(); ++k) data[k] = dfdy_[k] + cj * dfdyp_[k];
  return 0;
}

Eigen::SparseMatrix<double> SparseBusJacobian::matrix(double t, double cj, const double* y,
                                                      const double* yp) {
  reuse_.invalidate();  // the partials below are not IDA's
  if (!partials(t, 0.0, cj, y, yp))
    throw NumericalError(t, model_->describe(y), "the model's residual is not finite");
  const auto n = static_cast<Eigen::Index>(model_->size());
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(row_.size());
  for (Eigen::Index col = 0; col < n; ++col)
    for (auto k = colptr_[static_cast<std::size_t>(col)];
         k < colptr_[static_cast<std::size_t>(col) + 1]; ++k) {
      const auto kk = static_cast<std::size_t>(k);
      entries.emplace_back(static_cast<Eigen::Index>(row_[kk]), col, dfdy_[kk] + cj * dfdyp_[kk]);
    }
  Eigen::SparseMatrix<double> j(n, n);
  j.setFromTriplets(entries.begin(), entries.end());
  return j;
}

Eigen::VectorXd SparseBusJacobian::newton_step(double t, const std::vector<double>& y,
                                               const std::vector<int>& alg,
                                               const Eigen::VectorXd& fa) {
  reuse_.invalidate();  // the partials below are not IDA's
  const std::vector<double> zero(y.size(), 0.0);
  if (!partials(t, 0.0, 0.0, y.data(), zero.data())) return {};
  std::vector<int> index(y.size(), -1);
  for (std::size_t a = 0; a < alg.size(); ++a)
    index[static_cast<std::size_t>(alg[a])] = static_cast<int>(a);
  std::vector<Eigen::Triplet<double>> t_aa;
  for (std::size_t a = 0; a < alg.size(); ++a) {
    const auto col = static_cast<std::size_t>(alg[a]);
    for (auto k = colptr_[col]; k < colptr_[col + 1]; ++k) {
      const int r = index[static_cast<std::size_t>(row_[static_cast<std::size_t>(k)])];
      if (r >= 0) t_aa.emplace_back(r, static_cast<int>(a), dfdy_[static_cast<std::size_t>(k)]);
    }
  }
  const auto na = static_cast<Eigen::Index>(alg.size());
  Eigen::SparseMatrix<double> j(na, na);
  j.setFromTriplets(t_aa.begin(), t_aa.end());
  j.makeCompressed();
  Eigen::KLU<Eigen::SparseMatrix<double>> lu;
  lu.compute(j);
  if (lu.info() != Eigen::Success) return {};
  Eigen::VectorXd dx = lu.solve(-fa);
  if (lu.info() != Eigen::Success || !dx.allFinite()) return {};
  return dx;
}

}  // namespace ibrsim
