// GCC 12's -Wuse-after-free reports a false positive inside Spectra's UpperHessenbergEigen (an
// Eigen temporary freed by a resize, at Eigen's Memory.h): off for this file, whose own code
// allocates only through Eigen and the standard library.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wuse-after-free"
#endif
#include "analysis/smallsignal.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Spectra/GenEigsComplexShiftSolver.h>
#include <fmt/format.h>
#include <Eigen/KLUSupport>

#include "core/complex.h"
#include "core/error.h"

namespace ibrsim {

namespace {

std::string state_text(const DaeView& dae, const std::vector<double>& y) {
  return dae.describe ? dae.describe(y.data()) : std::string();
}

// F(yy, yy') into r, next to the operating point y0; a residual that is not finite there is a
// numerical failure with the point's state.
void residual_near(const DaeView& dae, const std::vector<double>& y0, const std::vector<double>& yy,
                   const std::vector<double>& yyp, std::vector<double>& r) {
  if (!dae.residual(yy.data(), yyp.data(), r.data()))
    throw NumericalError(dae.time_s, state_text(dae, y0),
                         "small-signal analysis: the model's equations are not finite next to "
                         "the operating point");
}

std::string name_of(const DaeView& dae, int k) {
  return k < static_cast<int>(dae.names.size()) ? dae.names[k] : fmt::format("y[{}]", k);
}

// The variables that carry a null vector of a singular block (the largest components first).
std::string null_space_text(const DaeView& dae, const std::vector<int>& vars,
                            const Eigen::VectorXd& null) {
  std::vector<int> order(vars.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return std::fabs(null(a)) > std::fabs(null(b)); });
  const double top = order.empty() ? 0.0 : std::fabs(null(order.front()));
  std::vector<std::string> names;
  for (int k : order) {
    if (names.size() >= 4 || std::fabs(null(k)) < 0.1 * top) break;
    names.push_back(name_of(dae, vars[k]));
  }
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) out += (i ? ", " : "") + names[i];
  return out;
}

// The right singular vector of the smallest singular value: the direction a singular block
// does not see (the error path only, so the SVD's cost does not matter).
Eigen::VectorXd smallest_singular_vector(const Eigen::MatrixXd& m) {
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(m, Eigen::ComputeFullV);
  return svd.matrixV().col(m.cols() - 1);
}

}  // namespace

Linearisation linearise(const DaeView& dae, const std::vector<double>& y0,
                        const std::vector<double>& yp0) {
  const int n = dae.n;
  IBRSIM_CHECK(static_cast<int>(y0.size()) == n && static_cast<int>(yp0.size()) == n &&
                   static_cast<int>(dae.differential.size()) == n,
               "linearise: sizes differ");
  std::vector<double> y = y0, yp = yp0, rp(n), rm(n), r0(n);
  auto eval = [&](const std::vector<double>& yy, const std::vector<double>& yyp,
                  std::vector<double>& r) { residual_near(dae, y0, yy, yyp, r); };
  eval(y, yp, r0);
  // J = ∂F/∂y by central differences.
  Eigen::MatrixXd jac(n, n), e(n, n);
  for (int j = 0; j < n; ++j) {
    const double h = 1e-6 * std::max(1.0, std::fabs(y0[j]));
    y[j] = y0[j] + h;
    eval(y, yp, rp);
    y[j] = y0[j] - h;
    eval(y, yp, rm);
    y[j] = y0[j];
    for (int i = 0; i < n; ++i) jac(i, j) = (rp[i] - rm[i]) / (2.0 * h);
  }
  // E = ∂F/∂y': F is linear in y', so a unit step is exact up to rounding.
  for (int j = 0; j < n; ++j) {
    yp[j] = yp0[j] + 1.0;
    eval(y, yp, rp);
    yp[j] = yp0[j];
    for (int i = 0; i < n; ++i) e(i, j) = rp[i] - r0[i];
  }
  Linearisation lin;
  for (int k = 0; k < n; ++k)
    (dae.differential[k] != 0.0 ? lin.states : lin.algebraic).push_back(k);
  const auto nx = static_cast<Eigen::Index>(lin.states.size());
  const auto nz = static_cast<Eigen::Index>(lin.algebraic.size());
  // Semi-explicit: y' enters only the differential rows, and only through differential
  // variables.
  const double e_scale = 1.0 + e.cwiseAbs().maxCoeff();
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      if (dae.differential[i] == 0.0 || dae.differential[j] == 0.0)
        IBRSIM_CHECK(std::fabs(e(i, j)) <= 1e-9 * e_scale,
                     fmt::format("linearise: ∂F/∂y' has an entry ({}, {}) = {} outside the "
                                 "differential block",
                                 name_of(dae, i), name_of(dae, j), e(i, j)));
  auto block = [](const Eigen::MatrixXd& m, const std::vector<int>& rows,
                  const std::vector<int>& cols) {
    Eigen::MatrixXd b(static_cast<Eigen::Index>(rows.size()),
                      static_cast<Eigen::Index>(cols.size()));
    for (std::size_t i = 0; i < rows.size(); ++i)
      for (std::size_t j = 0; j < cols.size(); ++j)
        b(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = m(rows[i], cols[j]);
    return b;
  };
  const Eigen::MatrixXd jxx = block(jac, lin.states, lin.states);
  Eigen::MatrixXd reduced = jxx;
  lin.gy_rcond = 1.0;
  if (nz > 0 && nx > 0) {
    const Eigen::MatrixXd jzz = block(jac, lin.algebraic, lin.algebraic);
    // Singular: a pivot below 1e-12 of the whole Jacobian's largest entry (an absolute scale:
    // a relative threshold would call a 1×1 block of 1e-20 regular).
    Eigen::FullPivLU<Eigen::MatrixXd> lu(jzz);
    const double scale = std::max(1.0, jac.cwiseAbs().maxCoeff());
    const double max_pivot = lu.maxPivot();
    if (max_pivot > 1e-12 * scale) lu.setThreshold(1e-12 * scale / max_pivot);
    const Eigen::Index rank = max_pivot > 1e-12 * scale ? lu.rank() : 0;
    const Eigen::PartialPivLU<Eigen::MatrixXd> plu(jzz);
    lin.gy_rcond = rank == nz ? plu.rcond() : 0.0;
    if (rank < nz || !(lin.gy_rcond > 1e-14))
      throw NumericalError(
          dae.time_s, state_text(dae, y0),
          fmt::format("small-signal analysis: the Jacobian g_y of the {} algebraic equations "
                      "is singular (rank {}, reciprocal condition {:.2g}): the algebraic "
                      "variables are not determined by the states at this point (an impasse "
                      "point, e.g. an ideal converter at the nose of its voltage curve), so "
                      "the linearisation does not exist; the degenerate direction is in {}",
                      nz, rank, lin.gy_rcond,
                      null_space_text(dae, lin.algebraic, smallest_singular_vector(jzz))),
          NumericalError::Kind::kNoSolution);
    const Eigen::MatrixXd jxz = block(jac, lin.states, lin.algebraic);
    const Eigen::MatrixXd jzx = block(jac, lin.algebraic, lin.states);
    reduced -= jxz * lu.solve(jzx);
  }
  if (nx > 0) {
    const Eigen::MatrixXd exx = block(e, lin.states, lin.states);
    Eigen::FullPivLU<Eigen::MatrixXd> lu(exx);
    lu.setThreshold(1e-12);
    if (lu.rank() < nx)
      throw NumericalError(dae.time_s, state_text(dae, y0),
                           fmt::format("small-signal analysis: the coefficient of y' of the "
                                       "differential equations is singular (rank {} of {}): "
                                       "a state's time derivative vanishes from its equation "
                                       "here (e.g. a DC link at zero voltage)",
                                       lu.rank(), nx),
                           NumericalError::Kind::kNoSolution);
    lin.a = -lu.solve(reduced);
  } else {
    lin.a.resize(0, 0);
  }
  if (!lin.a.allFinite())
    throw NumericalError(dae.time_s, state_text(dae, y0),
                         "small-signal analysis: the state matrix is not finite");
  return lin;
}

EigenAnalysis eigen_analysis(const Eigen::MatrixXd& a) {
  EigenAnalysis out;
  const Eigen::Index n = a.rows();
  if (n == 0) return out;
  Eigen::EigenSolver<Eigen::MatrixXd> es(a, true);
  if (es.info() != Eigen::Success)
    throw NumericalError(-1.0, fmt::format("{} states", n),
                         "small-signal analysis: the eigenvalue iteration (QR) did not converge");
  const Eigen::VectorXcd lambda = es.eigenvalues();
  const Eigen::MatrixXcd v = es.eigenvectors();
  // The left eigenvectors from Aᵀ's own eigen-decomposition (Aᵀ·u = λ·u gives uᵀ·A = λ·uᵀ),
  // each eigenvalue of A matched with the nearest unused one of Aᵀ: unlike the rows of V⁻¹,
  // they stay accurate for the simple modes when another eigenvalue is defective (cascaded
  // identical lags make Jordan blocks).
  Eigen::EigenSolver<Eigen::MatrixXd> est(a.transpose(), true);
  if (est.info() != Eigen::Success)
    throw NumericalError(-1.0, fmt::format("{} states", n),
                         "small-signal analysis: the eigenvalue iteration (QR) did not converge");
  const Eigen::VectorXcd lambda_t = est.eigenvalues();
  const Eigen::MatrixXcd u = est.eigenvectors();
  std::vector<bool> used(static_cast<std::size_t>(n), false);
  std::vector<Eigen::Index> match(static_cast<std::size_t>(n), 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Index best = -1;
    for (Eigen::Index j = 0; j < n; ++j)
      if (!used[static_cast<std::size_t>(j)] &&
          (best < 0 || std::abs(lambda_t(j) - lambda(i)) < std::abs(lambda_t(best) - lambda(i))))
        best = j;
    used[static_cast<std::size_t>(best)] = true;
    match[static_cast<std::size_t>(i)] = best;
  }
  // Right eigenvectors of unit length; the left ones biorthonormal to them (wᵀ·v = 1) within
  // each cluster of equal eigenvalues: a repeated eigenvalue with a full set of eigenvectors
  // (two identical, decoupled lags) has eigenvectors only up to a basis of its eigenspace, on
  // both sides.
  Eigen::MatrixXcd right = v, left(n, n);
  for (Eigen::Index i = 0; i < n; ++i) right.col(i) /= right.col(i).norm();
  std::vector<bool> done(static_cast<std::size_t>(n), false);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (done[static_cast<std::size_t>(i)]) continue;
    std::vector<Eigen::Index> cluster;
    for (Eigen::Index j = i; j < n; ++j)
      if (!done[static_cast<std::size_t>(j)] &&
          std::abs(lambda(j) - lambda(i)) <= 1e-8 * (1.0 + std::abs(lambda(i)))) {
        cluster.push_back(j);
        done[static_cast<std::size_t>(j)] = true;
      }
    const auto k = static_cast<Eigen::Index>(cluster.size());
    Eigen::MatrixXcd vc(n, k), uc(n, k);
    for (Eigen::Index c = 0; c < k; ++c) {
      vc.col(c) = right.col(cluster[static_cast<std::size_t>(c)]);
      uc.col(c) = u.col(match[static_cast<std::size_t>(cluster[static_cast<std::size_t>(c)])]);
      uc.col(c) /= uc.col(c).norm();
    }
    const Eigen::MatrixXcd mvu = uc.transpose() * vc;  // k × k
    const Eigen::FullPivLU<Eigen::MatrixXcd> lu(mvu);
    Eigen::MatrixXcd wc;  // rows: the left eigenvectors
    if (lu.isInvertible())
      wc = lu.inverse() * uc.transpose();
    else
      wc = uc.transpose();  // defective: w·v ≈ 0, the condition below says so
    for (Eigen::Index c = 0; c < k; ++c)
      left.col(cluster[static_cast<std::size_t>(c)]) = wc.row(c).transpose();
  }
  std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), Eigen::Index{0});
  // A conjugate pair has the same real part bit for bit (the real Schur form's 2×2 blocks).
  std::sort(order.begin(), order.end(), [&](Eigen::Index p, Eigen::Index q) {
    if (lambda(p).real() != lambda(q).real()) return lambda(p).real() > lambda(q).real();
    return lambda(p).imag() > lambda(q).imag();
  });
  out.zero_threshold = kZeroEigenvalue * std::max(1.0, a.cwiseAbs().colwise().sum().maxCoeff());
  for (Eigen::Index i : order) {
    Mode m;
    m.lambda = lambda(i);
    const double mag = std::abs(m.lambda);
    m.zero = mag < out.zero_threshold;
    m.frequency_hz = std::fabs(m.lambda.imag()) / (2.0 * kPi);
    m.damping_ratio = m.zero ? 0.0 : -m.lambda.real() / mag;
    m.right = right.col(i);
    m.left = left.col(i);
    const std::complex<double> wv = m.left.transpose() * m.right;
    // ‖w‖·‖v‖/|wᵀ·v| with ‖v‖ = 1.
    m.condition = std::abs(wv) > 0.0 && m.left.allFinite()
                      ? m.left.norm() / std::abs(wv)
                      : std::numeric_limits<double>::infinity();
    out.worst_condition = std::max(out.worst_condition, m.condition);
    m.participation.resize(static_cast<std::size_t>(n));
    double sum = 0.0;
    for (Eigen::Index q = 0; q < n; ++q) {
      const double p = std::abs(m.right(q) * m.left(q));
      m.participation[static_cast<std::size_t>(q)] = p;
      sum += p;
    }
    if (sum > 0.0 && std::isfinite(sum))
      for (double& p : m.participation) p /= sum;
    out.modes.push_back(std::move(m));
  }
  return out;
}

std::vector<int> least_damped(const EigenAnalysis& e, int k) {
  std::vector<int> idx;
  for (std::size_t i = 0; i < e.modes.size(); ++i)
    if (!e.modes[i].zero && e.modes[i].lambda.imag() >= 0.0) idx.push_back(static_cast<int>(i));
  std::stable_sort(idx.begin(), idx.end(), [&](int p, int q) {
    const Mode &a = e.modes[static_cast<std::size_t>(p)], &b = e.modes[static_cast<std::size_t>(q)];
    if (a.damping_ratio != b.damping_ratio) return a.damping_ratio < b.damping_ratio;
    return a.lambda.real() > b.lambda.real();
  });
  if (static_cast<int>(idx.size()) > k) idx.resize(static_cast<std::size_t>(std::max(0, k)));
  return idx;
}

}  // namespace ibrsim

// ---- Large systems ----------------------------------------------------------------------------

namespace ibrsim {

namespace {

using SparseD = Eigen::SparseMatrix<double>;
using SparseC = Eigen::SparseMatrix<std::complex<double>>;

// Greedy colouring of the columns: no two columns of a group share a row of the pattern.
std::vector<std::vector<int>> column_groups(const std::vector<std::vector<int>>& pattern, int n) {
  std::vector<std::vector<int>> cols_of_row(static_cast<std::size_t>(n));
  for (int c = 0; c < n; ++c)
    for (int r : pattern[static_cast<std::size_t>(c)])
      cols_of_row[static_cast<std::size_t>(r)].push_back(c);
  std::vector<int> colour(static_cast<std::size_t>(n), -1);
  std::vector<int> seen;  // seen[g] == c: group g is taken for column c
  std::vector<std::vector<int>> groups;
  for (int c = 0; c < n; ++c) {
    for (int r : pattern[static_cast<std::size_t>(c)])
      for (int o : cols_of_row[static_cast<std::size_t>(r)])
        if (const int g = colour[static_cast<std::size_t>(o)]; g >= 0)
          seen[static_cast<std::size_t>(g)] = c;
    int g = 0;
    while (g < static_cast<int>(groups.size()) && seen[static_cast<std::size_t>(g)] == c) ++g;
    if (g == static_cast<int>(groups.size())) {
      groups.emplace_back();
      seen.push_back(-1);
    }
    groups[static_cast<std::size_t>(g)].push_back(c);
    colour[static_cast<std::size_t>(c)] = g;
  }
  return groups;
}

// The block of a sparse matrix: rows and columns through maps (−1: not in the block).
SparseD sparse_block(const SparseD& m, const std::vector<int>& row_map, int rows,
                     const std::vector<int>& col_map, int cols) {
  std::vector<Eigen::Triplet<double>> t;
  for (int c = 0; c < m.outerSize(); ++c) {
    const int cc = col_map[static_cast<std::size_t>(c)];
    if (cc < 0) continue;
    for (SparseD::InnerIterator it(m, c); it; ++it) {
      const int rr = row_map[static_cast<std::size_t>(it.row())];
      if (rr >= 0) t.emplace_back(rr, cc, it.value());
    }
  }
  SparseD b(rows, cols);
  b.setFromTriplets(t.begin(), t.end());
  b.makeCompressed();
  return b;
}

std::vector<int> index_map(const std::vector<int>& vars, int n) {
  std::vector<int> map(static_cast<std::size_t>(n), -1);
  for (std::size_t k = 0; k < vars.size(); ++k)
    map[static_cast<std::size_t>(vars[k])] = static_cast<int>(k);
  return map;
}

double norm1(const SparseD& m) {
  double best = 0.0;
  for (int c = 0; c < m.outerSize(); ++c) {
    double s = 0.0;
    for (SparseD::InnerIterator it(m, c); it; ++it) s += std::fabs(it.value());
    best = std::max(best, s);
  }
  return best;
}

// Hager's estimate of ‖B⁻¹‖₁ (Higham, Accuracy and Stability, Alg. 15.1) from solves with B and
// Bᵀ; `direction` gets the vector B⁻¹ amplifies most (near a null vector of a singular B).
template <class Lu>
double inverse_norm1(const Lu& lu, const Lu& lu_t, Eigen::Index n, Eigen::VectorXd& direction) {
  Eigen::VectorXd x = Eigen::VectorXd::Constant(n, 1.0 / static_cast<double>(n));
  double est = 0.0;
  for (int it = 0; it < 5; ++it) {
    const Eigen::VectorXd y = lu.solve(x);
    if (!y.allFinite()) return std::numeric_limits<double>::infinity();
    direction = y;
    est = y.lpNorm<1>();
    Eigen::VectorXd xi(n);
    for (Eigen::Index k = 0; k < n; ++k) xi(k) = y(k) >= 0.0 ? 1.0 : -1.0;
    const Eigen::VectorXd z = lu_t.solve(xi);
    if (!z.allFinite()) return std::numeric_limits<double>::infinity();
    Eigen::Index j = 0;
    const double zmax = z.cwiseAbs().maxCoeff(&j);
    if (zmax <= z.dot(x)) break;
    x.setZero();
    x(j) = 1.0;
  }
  return est;
}

// Participation, condition, frequency and damping of a mode from λ and its (unnormalised)
// right and left eigenvectors; false when wᵀ·v vanishes.
void finish_mode(Mode& m, double zero_threshold) {
  const double mag = std::abs(m.lambda);
  m.zero = mag < zero_threshold;
  m.frequency_hz = std::fabs(m.lambda.imag()) / (2.0 * kPi);
  m.damping_ratio = m.zero ? 0.0 : -m.lambda.real() / mag;
  m.right /= m.right.norm();
  const std::complex<double> wv0 = m.left.transpose() * m.right;
  if (std::abs(wv0) > 0.0) m.left /= wv0;
  const std::complex<double> wv = m.left.transpose() * m.right;
  m.condition = std::abs(wv) > 0.0 && m.left.allFinite() ? m.left.norm() / std::abs(wv)
                                                         : std::numeric_limits<double>::infinity();
  const auto n = m.right.size();
  m.participation.assign(static_cast<std::size_t>(n), 0.0);
  double sum = 0.0;
  for (Eigen::Index q = 0; q < n; ++q) {
    const double p = std::abs(m.right(q) * m.left(q));
    m.participation[static_cast<std::size_t>(q)] = p;
    sum += p;
  }
  if (sum > 0.0 && std::isfinite(sum))
    for (double& p : m.participation) p /= sum;
}

void sort_modes(EigenAnalysis& e) {
  std::stable_sort(e.modes.begin(), e.modes.end(), [](const Mode& p, const Mode& q) {
    if (p.lambda.real() != q.lambda.real()) return p.lambda.real() > q.lambda.real();
    return p.lambda.imag() > q.lambda.imag();
  });
  e.worst_condition = 1.0;
  for (const Mode& m : e.modes) e.worst_condition = std::max(e.worst_condition, m.condition);
}

// The pencil M(s) = J + s·E (n × n, complex).
SparseC pencil(const SparseJacobians& sj, std::complex<double> s) {
  SparseC m = sj.j.cast<std::complex<double>>() + s * sj.e.cast<std::complex<double>>();
  m.makeCompressed();
  return m;
}

// Spectra's operator: y = Re{(A − σI)⁻¹·x} through the factorised pencil M(σ).
class PencilShiftSolve {
 public:
  using Scalar = double;
  PencilShiftSolve(const SparseJacobians& sj, ShiftInvertStats& stats)
      : sj_(&sj), stats_(&stats), rhs_(sj.j.rows()), x_full_(sj.j.rows()) {}
  Eigen::Index rows() const { return static_cast<Eigen::Index>(sj_->states.size()); }
  Eigen::Index cols() const { return rows(); }
  void set_shift(double sr, double si) {
    lu_.compute(pencil(*sj_, {sr, si}));
    ++stats_->factorisations;
    if (lu_.info() != Eigen::Success)
      throw NumericalError(-1.0, fmt::format("shift {}{:+}j", sr, si),
                           "small-signal analysis: the shifted pencil J + σ·E is singular (σ is "
                           "an eigenvalue, or g_y is singular): choose another shift",
                           NumericalError::Kind::kNoSolution);
  }
  void perform_op(const double* x_in, double* y_out) const {
    const auto nx = rows();
    x_full_.setZero();
    for (Eigen::Index k = 0; k < nx; ++k)
      x_full_(sj_->states[static_cast<std::size_t>(k)]) = x_in[k];
    rhs_ = -(sj_->e * x_full_);
    const Eigen::VectorXcd u = lu_.solve(rhs_.cast<std::complex<double>>());
    for (Eigen::Index k = 0; k < nx; ++k)
      y_out[k] = u(sj_->states[static_cast<std::size_t>(k)]).real();
    ++stats_->arnoldi_operations;
  }

 private:
  const SparseJacobians* sj_;
  ShiftInvertStats* stats_;
  Eigen::KLU<SparseC> lu_;
  mutable Eigen::VectorXd rhs_, x_full_;
};

// λ, v and w of the eigenvalue near `lambda0` by inverse iteration on M(λ) and M(λ)ᵀ, and the
// two-sided Rayleigh quotient; false when M(λ) cannot be factorised.
bool refine_mode(const SparseJacobians& sj, std::complex<double> lambda0, Mode& m,
                 ShiftInvertStats& stats) {
  const Eigen::Index n = sj.j.rows();
  // A shift a hair off λ: M(λ) itself is singular up to rounding.
  const std::complex<double> s = lambda0 * (1.0 + 1e-10) + std::complex<double>(1e-12, 1e-12);
  const SparseC mm = pencil(sj, s);
  Eigen::KLU<SparseC> lu, lu_t;
  lu.compute(mm);
  const SparseC mt = mm.transpose();
  lu_t.compute(mt);
  stats.factorisations += 2;
  if (lu.info() != Eigen::Success || lu_t.info() != Eigen::Success) return false;
  const SparseC ec = sj.e.cast<std::complex<double>>();
  const SparseC ect = SparseC(ec.transpose());
  Eigen::VectorXcd u = Eigen::VectorXcd::Ones(n), q = Eigen::VectorXcd::Ones(n);
  for (Eigen::Index k = 0; k < n; ++k) {  // a start that no structure is orthogonal to
    u(k) = {1.0 + 0.1 * std::sin(1.0 + static_cast<double>(k)), 0.3};
    q(k) = {1.0 + 0.1 * std::cos(2.0 + static_cast<double>(k)), -0.2};
  }
  for (int it = 0; it < 3; ++it) {
    Eigen::VectorXcd bu = ec * u, bq = ect * q;
    if (it == 0) {
      bu = u;
      bq = q;
    }
    u = lu.solve(bu);
    q = lu_t.solve(bq);
    if (!u.allFinite() || !q.allFinite()) return false;
    u /= u.norm();
    q /= q.norm();
  }
  const std::complex<double> den = q.transpose() * (ec * u);
  const std::complex<double> num = q.transpose() * (sj.j.cast<std::complex<double>>() * u);
  m.lambda = std::abs(den) > 0.0 ? -num / den : lambda0;
  if (!std::isfinite(m.lambda.real()) || !std::isfinite(m.lambda.imag())) m.lambda = lambda0;
  const auto nx = static_cast<Eigen::Index>(sj.states.size());
  m.right.resize(nx);
  Eigen::VectorXcd qx = Eigen::VectorXcd::Zero(n);
  for (Eigen::Index k = 0; k < nx; ++k) {
    const int v = sj.states[static_cast<std::size_t>(k)];
    m.right(k) = u(v);
    qx(v) = q(v);
  }
  const Eigen::VectorXcd w = ect * qx;  // E_xxᵀ·q_x, on the state rows
  m.left.resize(nx);
  for (Eigen::Index k = 0; k < nx; ++k) m.left(k) = w(sj.states[static_cast<std::size_t>(k)]);
  return true;
}

double zero_threshold_of(const SparseJacobians& sj) {
  // A scale of A without forming it: ‖J‖₁ over the smallest coefficient of y' on the diagonal.
  double emin = std::numeric_limits<double>::infinity();
  for (int c : sj.states) emin = std::min(emin, std::fabs(sj.e.coeff(c, c)));
  const double scale = emin > 0.0 && std::isfinite(emin) ? sj.j_norm1 / emin : sj.j_norm1;
  return kZeroEigenvalue * std::max(1.0, scale);
}

}  // namespace

SparseJacobians sparse_jacobians(const DaeView& dae, const std::vector<double>& y0,
                                 const std::vector<double>& yp0) {
  const int n = dae.n;
  IBRSIM_CHECK(static_cast<int>(dae.pattern.size()) == n && static_cast<int>(y0.size()) == n &&
                   static_cast<int>(yp0.size()) == n &&
                   static_cast<int>(dae.differential.size()) == n,
               "sparse_jacobians: sizes differ, or no pattern");
  std::vector<double> y = y0, yp = yp0, rp(n), rm(n), r0(n);
  auto eval = [&](const std::vector<double>& yy, const std::vector<double>& yyp,
                  std::vector<double>& r) { residual_near(dae, y0, yy, yyp, r); };
  eval(y, yp, r0);
  const auto groups = column_groups(dae.pattern, n);
  std::vector<Eigen::Triplet<double>> tj, te;
  std::vector<double> h(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j)
    h[static_cast<std::size_t>(j)] = 1e-6 * std::max(1.0, std::fabs(y0[j]));
  for (const auto& g : groups) {
    for (int j : g) y[j] = y0[j] + h[static_cast<std::size_t>(j)];
    eval(y, yp, rp);
    for (int j : g) y[j] = y0[j] - h[static_cast<std::size_t>(j)];
    eval(y, yp, rm);
    for (int j : g) y[j] = y0[j];
    for (int j : g)
      for (int i : dae.pattern[static_cast<std::size_t>(j)])
        tj.emplace_back(i, j, (rp[i] - rm[i]) / (2.0 * h[static_cast<std::size_t>(j)]));
    // E: F is linear in y'.
    for (int j : g) yp[j] = yp0[j] + 1.0;
    eval(y, yp, rp);
    for (int j : g) yp[j] = yp0[j];
    for (int j : g)
      for (int i : dae.pattern[static_cast<std::size_t>(j)])
        if (rp[i] - r0[i] != 0.0) te.emplace_back(i, j, rp[i] - r0[i]);
  }
  SparseJacobians sj;
  sj.groups = static_cast<int>(groups.size());
  sj.j.resize(n, n);
  sj.j.setFromTriplets(tj.begin(), tj.end());
  sj.j.makeCompressed();
  sj.e.resize(n, n);
  sj.e.setFromTriplets(te.begin(), te.end());
  sj.e.makeCompressed();
  sj.j_norm1 = norm1(sj.j);
  for (int k = 0; k < n; ++k) (dae.differential[k] != 0.0 ? sj.states : sj.algebraic).push_back(k);
  double e_scale = 1.0;
  for (int c = 0; c < n; ++c)
    for (SparseD::InnerIterator it(sj.e, c); it; ++it)
      e_scale = std::max(e_scale, 1.0 + std::fabs(it.value()));
  for (int c = 0; c < n; ++c)
    for (SparseD::InnerIterator it(sj.e, c); it; ++it)
      if (dae.differential[static_cast<std::size_t>(it.row())] == 0.0 ||
          dae.differential[static_cast<std::size_t>(c)] == 0.0)
        IBRSIM_CHECK(
            std::fabs(it.value()) <= 1e-9 * e_scale,
            fmt::format("sparse_jacobians: ∂F/∂y' has an entry ({}, {}) = {} outside "
                        "the differential block",
                        name_of(dae, static_cast<int>(it.row())), name_of(dae, c), it.value()));
  return sj;
}

namespace {

// g_y (J_zz) factorised, or NumericalError (kNoSolution) when it is singular: KLU meets a zero
// pivot, Hager's estimate of its reciprocal condition is below 1e-14, or ‖J_zz⁻¹‖₁ exceeds
// 1e12 of the whole Jacobian's largest entry (as the dense path: relative and absolute, since a
// 1×1 block of 1e-20 has condition 1). Returns the reciprocal condition estimate.
double factorise_gy(const DaeView& dae, const SparseJacobians& sj, const std::vector<double>& y0,
                    const SparseD& jzz, Eigen::KLU<SparseD>& lu) {
  const auto nz = static_cast<Eigen::Index>(jzz.rows());
  const SparseD jzz_t = SparseD(jzz.transpose());
  Eigen::KLU<SparseD> lu_t;
  lu.compute(jzz);
  lu_t.compute(jzz_t);
  Eigen::VectorXd direction = Eigen::VectorXd::Zero(nz);
  double rcond = 0.0, inv = std::numeric_limits<double>::infinity();
  if (lu.info() == Eigen::Success && lu_t.info() == Eigen::Success) {
    inv = inverse_norm1(lu, lu_t, nz, direction);
    rcond = std::isfinite(inv) && inv > 0.0 ? 1.0 / (norm1(jzz) * inv) : 0.0;
  }
  double jmax = 1.0;
  for (int c = 0; c < sj.j.outerSize(); ++c)
    for (SparseD::InnerIterator it(sj.j, c); it; ++it) jmax = std::max(jmax, std::fabs(it.value()));
  if (rcond > 1e-14 && inv * jmax < 1e12) return rcond;
  // The degenerate direction: Hager's vector, or (KLU stopped at a zero pivot) the SVD of a
  // block small enough to afford it.
  std::string where = "the variables of a structurally or numerically dependent set";
  if (std::isfinite(inv) || nz <= 1500) {
    const Eigen::VectorXd null =
        std::isfinite(inv) ? direction : smallest_singular_vector(Eigen::MatrixXd(jzz));
    where = null_space_text(dae, sj.algebraic, null);
  }
  throw NumericalError(
      dae.time_s, state_text(dae, y0),
      fmt::format("small-signal analysis: the Jacobian g_y of the {} algebraic equations is "
                  "singular (sparse LU, reciprocal condition estimate {:.2g}): the algebraic "
                  "variables are not determined by the states at this point (an impasse point), "
                  "so the linearisation does not exist; the degenerate direction is in {}",
                  nz, rcond, where),
      NumericalError::Kind::kNoSolution);
}

void check_exx(const DaeView& dae, const std::vector<double>& y0, const SparseD& exx) {
  Eigen::KLU<SparseD> lu;
  lu.compute(exx);
  if (lu.info() != Eigen::Success)
    throw NumericalError(dae.time_s, state_text(dae, y0),
                         "small-signal analysis: the coefficient of y' of the differential "
                         "equations is singular: a state's time derivative vanishes from its "
                         "equation here",
                         NumericalError::Kind::kNoSolution);
}

}  // namespace

double check_sparse_blocks(const DaeView& dae, const SparseJacobians& sj,
                           const std::vector<double>& y0) {
  const int n = static_cast<int>(sj.j.rows());
  const auto nx = static_cast<int>(sj.states.size());
  const auto nz = static_cast<int>(sj.algebraic.size());
  const std::vector<int> xmap = index_map(sj.states, n), zmap = index_map(sj.algebraic, n);
  if (nx > 0) check_exx(dae, y0, sparse_block(sj.e, xmap, nx, xmap, nx));
  if (nz == 0 || nx == 0) return 1.0;
  Eigen::KLU<SparseD> lu;
  return factorise_gy(dae, sj, y0, sparse_block(sj.j, zmap, nz, zmap, nz), lu);
}

Linearisation reduce_sparse(const DaeView& dae, const SparseJacobians& sj,
                            const std::vector<double>& y0) {
  const int n = static_cast<int>(sj.j.rows());
  const auto nx = static_cast<int>(sj.states.size());
  const auto nz = static_cast<int>(sj.algebraic.size());
  const std::vector<int> xmap = index_map(sj.states, n), zmap = index_map(sj.algebraic, n);
  Linearisation lin;
  lin.states = sj.states;
  lin.algebraic = sj.algebraic;
  lin.gy_rcond = 1.0;
  Eigen::MatrixXd reduced = Eigen::MatrixXd(sparse_block(sj.j, xmap, nx, xmap, nx));
  if (nz > 0 && nx > 0) {
    const SparseD jzz = sparse_block(sj.j, zmap, nz, zmap, nz);
    Eigen::KLU<SparseD> lu;
    lin.gy_rcond = factorise_gy(dae, sj, y0, jzz, lu);
    const Eigen::MatrixXd jzx = Eigen::MatrixXd(sparse_block(sj.j, zmap, nz, xmap, nx));
    const Eigen::MatrixXd x = lu.solve(jzx);  // one solve per state column
    const SparseD jxz = sparse_block(sj.j, xmap, nx, zmap, nz);
    reduced -= jxz * x;
  }
  if (nx > 0) {
    const Eigen::MatrixXd exx = Eigen::MatrixXd(sparse_block(sj.e, xmap, nx, xmap, nx));
    Eigen::FullPivLU<Eigen::MatrixXd> lu(exx);
    lu.setThreshold(1e-12);
    if (lu.rank() < nx)
      throw NumericalError(dae.time_s, state_text(dae, y0),
                           fmt::format("small-signal analysis: the coefficient of y' of the "
                                       "differential equations is singular (rank {} of {})",
                                       lu.rank(), nx),
                           NumericalError::Kind::kNoSolution);
    lin.a = -lu.solve(reduced);
  }
  if (!lin.a.allFinite())
    throw NumericalError(dae.time_s, state_text(dae, y0),
                         "small-signal analysis: the state matrix is not finite");
  return lin;
}

EigenAnalysis eigen_near(const SparseJacobians& sj, std::complex<double> sigma, int k,
                         ShiftInvertStats* stats) {
  ShiftInvertStats local;
  ShiftInvertStats& st = stats ? *stats : local;
  const auto nx = static_cast<Eigen::Index>(sj.states.size());
  EigenAnalysis out;
  out.zero_threshold = zero_threshold_of(sj);
  IBRSIM_CHECK(k >= 1 && k <= nx - 2, "eigen_near: 1 ≤ k ≤ states − 2");
  PencilShiftSolve op(sj, st);
  // Re{(A − σI)⁻¹} has the same eigenvalue for λ and its conjugate: 2k Ritz values give the k
  // modes (pairs counted once) nearest σ.
  const Eigen::Index nev = std::min<Eigen::Index>(2 * k, nx - 2);
  const Eigen::Index ncv = std::min<Eigen::Index>(nx, std::max<Eigen::Index>(2 * nev + 1, 20));
  Spectra::GenEigsComplexShiftSolver<PencilShiftSolve> eigs(op, nev, ncv, sigma.real(),
                                                            sigma.imag());
  eigs.init();
  eigs.compute(Spectra::SortRule::LargestMagn, 1000, 1e-12);
  if (eigs.info() != Spectra::CompInfo::Successful)
    throw NumericalError(-1.0,
                         fmt::format("{} states, shift {}{:+}j", nx, sigma.real(), sigma.imag()),
                         "small-signal analysis: the shift-and-invert Arnoldi iteration "
                         "(Spectra) did not converge");
  const Eigen::VectorXcd values = eigs.eigenvalues();
  std::vector<std::complex<double>> found;
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    std::complex<double> l = values(i);
    if (std::fabs(l.imag()) <= 1e-10 * std::max(1.0, std::abs(l))) l = {l.real(), 0.0};
    if (l.imag() < 0.0) l = std::conj(l);  // the pair is represented by Im ≥ 0
    bool dup = false;
    for (const auto& f : found) dup = dup || std::abs(f - l) <= 1e-8 * (1.0 + std::abs(l));
    if (!dup) found.push_back(l);
  }
  auto distance = [&](std::complex<double> l) {
    return std::min(std::abs(l - sigma), std::abs(std::conj(l) - sigma));
  };
  std::stable_sort(found.begin(), found.end(),
                   [&](auto a, auto b) { return distance(a) < distance(b); });
  if (static_cast<int>(found.size()) > k) found.resize(static_cast<std::size_t>(k));
  for (const auto& l0 : found) {
    Mode m;
    if (!refine_mode(sj, l0, m, st))
      throw NumericalError(-1.0, fmt::format("eigenvalue {}{:+}j", l0.real(), l0.imag()),
                           "small-signal analysis: the pencil at an eigenvalue found could not "
                           "be factorised for its eigenvectors");
    if (l0.imag() == 0.0) {
      m.lambda = {m.lambda.real(), 0.0};  // its vectors keep a common phase: |v_k·w_k| holds
    } else if (m.lambda.imag() < 0.0) {
      m.lambda = std::conj(m.lambda);
      m.right = m.right.conjugate();
      m.left = m.left.conjugate();
    }
    finish_mode(m, out.zero_threshold);
    if (m.lambda.imag() != 0.0) {
      Mode c = m;
      c.lambda = std::conj(m.lambda);
      c.right = m.right.conjugate();
      c.left = m.left.conjugate();
      out.modes.push_back(std::move(c));
    }
    out.modes.push_back(std::move(m));
  }
  sort_modes(out);
  return out;
}

EigenAnalysis eigen_near_shifts(const SparseJacobians& sj,
                                const std::vector<std::complex<double>>& shifts, int k,
                                ShiftInvertStats* stats) {
  EigenAnalysis out;
  out.zero_threshold = zero_threshold_of(sj);
  for (const auto& s : shifts) {
    EigenAnalysis e = eigen_near(sj, s, k, stats);
    for (Mode& m : e.modes) {
      bool dup = false;
      for (const Mode& o : out.modes)
        dup = dup || std::abs(o.lambda - m.lambda) <= 1e-8 * (1.0 + std::abs(m.lambda));
      if (!dup) out.modes.push_back(std::move(m));
    }
  }
  sort_modes(out);
  return out;
}

}  // namespace ibrsim
