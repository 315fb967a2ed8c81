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
  neg_ = model.negative_sequence();
  const int neg_off = model.negative_offset();
  const auto& all = model.devices().all;
  columns_.resize(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) {
    const RmsPattern pat = all[i]->rms_pattern();
    const int o = model.device_offset(i);
    const int m = all[i]->rms_size();
    const int b = static_cast<int>(rows.node_of_device(i));
    const std::optional<std::size_t> src = neg_ ? neg_->source_of_device(i) : std::nullopt;
    // Its variables, its bus voltage, and a source's V2 unknown.
    const int n_cols = m + (src ? 4 : 2);
    for (int k = 0; k < n_cols; ++k) {
      Column c;
      if (k < m) {
        c.col = o + k;
      } else if (k < m + 2) {
        c.col = 2 * b + (k - m);
      } else {
        c.col = neg_off + 2 * static_cast<int>(*src) + (k - m - 2);
      }
      const int local = k < m        ? k
                        : k == m     ? kBusVoltageRe
                        : k == m + 1 ? kBusVoltageIm
                        : k == m + 2 ? kNegativeVoltageRe
                                     : kNegativeVoltageIm;
      for (const auto& [row, col] : pat.entries)
        if (col == local) c.rows.emplace_back(row, position(o + row, c.col));
      const bool injects =
          (k >= m && k < m + 2) ||
          std::find(pat.injection.begin(), pat.injection.end(), k) != pat.injection.end();
      if (injects) {
        c.bus_re = position(2 * b, c.col);
        c.bus_im = position(2 * b + 1, c.col);
      }
      const bool i2 = src && k < m &&
                      std::find(pat.negative_injection.begin(), pat.negative_injection.end(), k) !=
                          pat.negative_injection.end();
      if (i2) {
        for (int q = 0; q < 2 * static_cast<int>(neg_->size()); ++q)
          c.neg.push_back(position(neg_off + q, c.col));
        for (std::size_t n : neg_->fault_nodes())
          for (int d = 0; d < 2; ++d)
            c.fault.push_back(position(static_cast<int>(2 * n) + d, c.col));
      }
      columns_[i].push_back(std::move(c));
    }
  }
  if (neg_) {
    const int rows_n = 2 * static_cast<int>(neg_->size());
    for (int q = 0; q < rows_n; ++q) neg_diag_.push_back(position(neg_off + q, neg_off + q));
    for (std::size_t n : neg_->fault_nodes()) {
      std::vector<long> pos;
      for (int q = 0; q < rows_n; ++q)
        for (int d = 0; d < 2; ++d)
          pos.push_back(position(neg_off + q, static_cast<int>(2 * n) + d));
      neg_fault_.push_back(std::move(pos));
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
  if (neg_) negative_partials(y);
  // The nodes of the unbalanced fault or the open conductor applied whose bus rows the sources'
  // I2 reaches: (its index among the fault nodes, its index among the injection nodes).
  std::vector<std::pair<std::size_t, std::size_t>> fault_k;
  if (neg_) {
    const auto& fn = neg_->fault_nodes();
    const auto& in = neg_->injection_nodes();
    for (std::size_t q = 0; q < in.size(); ++q)
      if (!top.fixed[in[q]])
        fault_k.emplace_back(
            static_cast<std::size_t>(std::find(fn.begin(), fn.end(), in[q]) - fn.begin()), q);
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
    const std::optional<std::size_t> src = neg_ ? neg_->source_of_device(i) : std::nullopt;
    const Complex v20 = src ? model_->source_negative_voltage(*src, y) : Complex(0.0);
    // The device's injection (a source's I2 into *i2).
    auto eval = [&](Complex v, Complex v2, double* r, Complex* i2) {
      return src ? d.rms_residual_unbalanced(t, v, v2, yl_.data(), ypl_.data(), r, i2)
                 : d.rms_residual(t, v, yl_.data(), ypl_.data(), r);
    };
    yl_.assign(y + o, y + o + m);
    ypl_.assign(yp + o, yp + o + m);
    r0_.resize(static_cast<std::size_t>(m));
    r1_.resize(static_cast<std::size_t>(m));
    Complex i2_0 = 0.0, i2_1 = 0.0;
    const Complex i0 = eval(v0, v20, r0_.data(), &i2_0);
    if (!finite(i0) || !finite(i2_0)) return false;
    const auto& cols = columns_[i];
    for (std::size_t k = 0; k < cols.size(); ++k) {
      const Column& c = cols[k];
      const auto ki = static_cast<int>(k);
      const double inc = increment(y[c.col], yp[c.col], h, rtol_, atol_);
      Complex v = v0, v2 = v20;
      if (ki < m)
        yl_[k] += inc;
      else if (ki < m + 2)
        v += ki == m ? Complex(inc, 0.0) : Complex(0.0, inc);
      else
        v2 += ki == m + 2 ? Complex(inc, 0.0) : Complex(0.0, inc);
      const Complex i1 = eval(v, v2, r1_.data(), &i2_1);
      if (!finite(i1) || !finite(i2_1)) return false;
      if (ki < m) yl_[k] = y[c.col];
      for (const auto& [row, pos] : c.rows)
        dfdy_[static_cast<std::size_t>(pos)] =
            (r1_[static_cast<std::size_t>(row)] - r0_[static_cast<std::size_t>(row)]) / inc;
      if (c.bus_re >= 0 && !fixed) {
        const Complex di = (i1 - i0) * (top.row_scale[b] / inc);
        dfdy_[static_cast<std::size_t>(c.bus_re)] -= di.real();
        dfdy_[static_cast<std::size_t>(c.bus_im)] -= di.imag();
      }
      if (!c.neg.empty()) add_negative_chain(c, *src, (i2_1 - i2_0) / inc, fault_k, top);
      if (ki >= m || cj == 0.0) continue;
      // ∂F/∂y' of the variable, with y held.
      const double incp = (yp[c.col] + cj * inc) - yp[c.col];
      if (incp == 0.0) continue;
      ypl_[k] += incp;
      eval(v0, v20, r1_.data(), &i2_1);
      ypl_[k] = yp[c.col];
      for (const auto& [row, pos] : c.rows)
        dfdyp_[static_cast<std::size_t>(pos)] =
            (r1_[static_cast<std::size_t>(row)] - r0_[static_cast<std::size_t>(row)]) / incp;
    }
  }
  for (std::size_t k = 0; k < dfdy_.size(); ++k)
    if (!std::isfinite(dfdy_[k]) || !std::isfinite(dfdyp_[k])) return false;
  return true;
}

void SparseBusJacobian::negative_partials(const double* y) {
  const NegativeSequenceRows& neg = *neg_;
  const std::size_t s = neg.size(), rows_n = 2 * s;
  for (long p : neg_diag_) dfdy_[static_cast<std::size_t>(p)] = 1.0;
  // Every relation is linear (affine in y through the fault's node, linear in I2): unit
  // differences give the coefficients up to round-off.
  ys_.assign(y, y + model_->size());
  const std::vector<double> v2(rows_n, 0.0);
  std::vector<Complex> i2(s, 0.0);
  r0_.resize(rows_n);
  r1_.resize(rows_n);
  neg.residual(ys_.data(), v2.data(), i2.data(), r0_.data());
  const auto& fn = neg.fault_nodes();
  for (std::size_t f = 0; f < fn.size(); ++f)
    for (std::size_t d = 0; d < 2; ++d) {
      double& x = ys_[2 * fn[f] + d];
      x += 1.0;
      neg.residual(ys_.data(), v2.data(), i2.data(), r1_.data());
      x = y[2 * fn[f] + d];
      for (std::size_t q = 0; q < rows_n; ++q)
        dfdy_[static_cast<std::size_t>(neg_fault_[f][2 * q + d])] = r1_[q] - r0_[q];
    }
  dv2_di2_.assign(rows_n * rows_n, 0.0);
  const std::vector<std::size_t>& nodes = neg.injection_nodes();
  fault_di2_.assign(s * nodes.size(), {Complex(0.0), Complex(0.0)});
  inj_.assign(rows_->nodes(), 0.0);
  for (std::size_t j = 0; j < s; ++j)
    for (std::size_t d = 0; d < 2; ++d) {
      i2[j] = d == 0 ? Complex(1.0, 0.0) : Complex(0.0, 1.0);
      neg.residual(ys_.data(), v2.data(), i2.data(), r1_.data());
      for (std::size_t q = 0; q < rows_n; ++q) dv2_di2_[q * rows_n + 2 * j + d] = r1_[q] - r0_[q];
      for (std::size_t n : nodes) inj_[n] = 0.0;
      neg.add_fault_injection(i2.data(), inj_.data());
      for (std::size_t q = 0; q < nodes.size(); ++q)
        (d == 0 ? fault_di2_[j * nodes.size() + q].first
                : fault_di2_[j * nodes.size() + q].second) = inj_[nodes[q]];
      i2[j] = 0.0;
    }
}

void SparseBusJacobian::add_negative_chain(
    const Column& c, std::size_t j, Complex di2,
    const std::vector<std::pair<std::size_t, std::size_t>>& fault_k, const BusTopology& top) {
  const std::size_t rows_n = 2 * neg_->size();
  for (std::size_t q = 0; q < rows_n; ++q)
    dfdy_[static_cast<std::size_t>(c.neg[q])] +=
        dv2_di2_[q * rows_n + 2 * j] * di2.real() + dv2_di2_[q * rows_n + 2 * j + 1] * di2.imag();
  const std::vector<std::size_t>& nodes = neg_->injection_nodes();
  for (const auto& [k, q] : fault_k) {
    const std::pair<Complex, Complex>& g = fault_di2_[j * nodes.size() + q];
    const Complex dinj = (g.first * di2.real() + g.second * di2.imag()) * top.row_scale[nodes[q]];
    dfdy_[static_cast<std::size_t>(c.fault[2 * k])] -= dinj.real();
    dfdy_[static_cast<std::size_t>(c.fault[2 * k + 1])] -= dinj.imag();
  }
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
