#include "analysis/smallsignal.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <fmt/format.h>

#include "core/complex.h"
#include "core/error.h"

namespace ibrsim {

namespace {

std::string state_text(const DaeView& dae, const std::vector<double>& y) {
  return dae.describe ? dae.describe(y.data()) : std::string();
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
                  std::vector<double>& r) {
    if (!dae.residual(yy.data(), yyp.data(), r.data()))
      throw NumericalError(dae.time_s, state_text(dae, y0),
                           "small-signal analysis: the model's equations are not finite next to "
                           "the operating point");
  };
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
