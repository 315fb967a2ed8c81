// Issue #27 (small-signal analysis), large systems: the sparse Jacobians by grouped differences,
// the elimination of the algebraic variables with a sparse LU, and the shift-and-invert
// eigenvalues (Spectra) on the augmented pencil, against the dense linearisation and the dense
// eigen-solve of the same DAE.
#include <algorithm>
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "analysis/smallsignal.h"
#include "core/complex.h"
#include "core/error.h"

namespace ibrsim {
namespace {

using Cx = std::complex<double>;

// A chain of N swing equations coupled through algebraic "terminal angles" z_i, variables
// [δ_i, ω_i, z_i] per link:
//   δ_i' = ω_i,   2H_i·ω_i' = P_i − b·sin(δ_i − z_i) − D·ω_i,
//   0 = 3·z_i − z_{i−1} − z_{i+1} − 0.5·sin(δ_i − z_i)
// (g_y tridiagonal and diagonally dominant: regular). Nonlinear, and at a point that is not an
// equilibrium: the linearisation does not need one.
constexpr int kLinks = 40;

DaeView chain_dae(bool with_pattern) {
  DaeView d;
  d.n = 3 * kLinks;
  d.differential.assign(static_cast<std::size_t>(d.n), 0.0);
  for (int i = 0; i < kLinks; ++i) {
    d.differential[static_cast<std::size_t>(3 * i)] = 1.0;
    d.differential[static_cast<std::size_t>(3 * i + 1)] = 1.0;
    d.names.push_back(fmt::format("m{}.delta", i));
    d.names.push_back(fmt::format("m{}.omega", i));
    d.names.push_back(fmt::format("m{}.z", i));
  }
  d.residual = [](const double* y, const double* yp, double* r) {
    for (int i = 0; i < kLinks; ++i) {
      const double dl = y[3 * i], w = y[3 * i + 1], z = y[3 * i + 2];
      const double h = 3.0 + 0.1 * i, p = 0.5 + 0.01 * i;
      const double zl = i > 0 ? y[3 * (i - 1) + 2] : 0.0;
      const double zr = i + 1 < kLinks ? y[3 * (i + 1) + 2] : 0.0;
      r[3 * i] = yp[3 * i] - w;
      r[3 * i + 1] = 2.0 * h * yp[3 * i + 1] - (p - 1.5 * std::sin(dl - z) - 0.8 * w);
      r[3 * i + 2] = 3.0 * z - zl - zr - 0.5 * std::sin(dl - z);
    }
    return true;
  };
  if (with_pattern) {
    d.pattern.resize(static_cast<std::size_t>(d.n));
    for (int i = 0; i < kLinks; ++i) {
      const int dl = 3 * i, w = 3 * i + 1, z = 3 * i + 2;
      d.pattern[static_cast<std::size_t>(dl)] = {dl, w, z};
      d.pattern[static_cast<std::size_t>(w)] = {dl, w};
      auto& pz = d.pattern[static_cast<std::size_t>(z)];
      pz = {w, z};
      if (i > 0) pz.push_back(3 * (i - 1) + 2);
      if (i + 1 < kLinks) pz.push_back(3 * (i + 1) + 2);
      std::sort(pz.begin(), pz.end());
    }
  }
  return d;
}

std::vector<double> chain_point() {
  std::vector<double> y(3 * kLinks);
  for (int i = 0; i < kLinks; ++i) {
    y[static_cast<std::size_t>(3 * i)] = 0.3 + 0.02 * i;
    y[static_cast<std::size_t>(3 * i + 1)] = 0.01 * std::sin(i);
    y[static_cast<std::size_t>(3 * i + 2)] = 0.1 * std::cos(i);
  }
  return y;
}

TEST(SmallSignalSparse, GroupedDifferencesGiveTheDenseStateMatrix) {
  const std::vector<double> y = chain_point(), yp(y.size(), 0.0);
  const Linearisation dense = linearise(chain_dae(false), y, yp);
  const DaeView d = chain_dae(true);
  const SparseJacobians sj = sparse_jacobians(d, y, yp);
  // The colouring groups the 120 columns into a handful (z_i conflicts with z_{i±2} only).
  EXPECT_LE(sj.groups, 8);
  EXPECT_EQ(sj.states, dense.states);
  EXPECT_EQ(sj.algebraic, dense.algebraic);
  const Linearisation sparse = reduce_sparse(d, sj, y);
  ASSERT_EQ(sparse.a.rows(), dense.a.rows());
  const double scale = dense.a.cwiseAbs().maxCoeff();
  EXPECT_LT((sparse.a - dense.a).cwiseAbs().maxCoeff(), 1e-12 * scale);
  // By hand: ∂δ_i'/∂ω_i = 1, ∂ω_i'/∂ω_i = −0.8/(2H_i).
  EXPECT_NEAR(sparse.a(0, 1), 1.0, 1e-12);
  EXPECT_NEAR(sparse.a(1, 1), -0.8 / 6.0, 1e-9);
  EXPECT_GT(sparse.gy_rcond, 0.05);  // diagonally dominant: well conditioned
  EXPECT_LT(sparse.gy_rcond, 1.0 + 1e-12);
  EXPECT_EQ(check_sparse_blocks(d, sj, y), sparse.gy_rcond);
}

// The eigenvalues nearest a shift by shift-and-invert on the pencil are the nearest ones of the
// dense solve, with the same participation factors; A·v = λ·v and wᵀ·A = λ·wᵀ hold.
TEST(SmallSignalSparse, ShiftAndInvertFindsTheNearestEigenvalues) {
  const std::vector<double> y = chain_point(), yp(y.size(), 0.0);
  const DaeView d = chain_dae(true);
  const SparseJacobians sj = sparse_jacobians(d, y, yp);
  const Linearisation lin = reduce_sparse(d, sj, y);
  const EigenAnalysis all = eigen_analysis(lin.a);
  const Cx sigma(-0.1, 0.55);
  const int k = 4;
  ShiftInvertStats stats;
  const EigenAnalysis near = eigen_near(sj, sigma, k, &stats);
  EXPECT_GT(stats.arnoldi_operations, 0);
  // The k modes (a pair counted once) of the dense solve nearest σ.
  std::vector<const Mode*> want;
  for (const Mode& m : all.modes)
    if (m.lambda.imag() >= 0.0) want.push_back(&m);
  auto dist = [&](Cx l) { return std::min(std::abs(l - sigma), std::abs(std::conj(l) - sigma)); };
  std::sort(want.begin(), want.end(),
            [&](const Mode* a, const Mode* b) { return dist(a->lambda) < dist(b->lambda); });
  want.resize(k);
  int upper = 0;
  for (const Mode& m : near.modes) upper += m.lambda.imag() >= 0.0 ? 1 : 0;
  EXPECT_EQ(upper, k);
  for (const Mode* w : want) {
    const Mode* got = nullptr;
    for (const Mode& m : near.modes)
      if (!got || std::abs(m.lambda - w->lambda) < std::abs(got->lambda - w->lambda)) got = &m;
    ASSERT_NE(got, nullptr);
    EXPECT_LT(std::abs(got->lambda - w->lambda), 1e-10 * std::abs(w->lambda)) << w->lambda;
    EXPECT_NEAR(got->damping_ratio, w->damping_ratio, 1e-10);
    for (std::size_t q = 0; q < w->participation.size(); ++q)
      EXPECT_NEAR(got->participation[q], w->participation[q], 1e-8) << q;
    const Eigen::MatrixXcd a = lin.a.cast<Cx>();
    EXPECT_LT((a * got->right - got->lambda * got->right).norm(), 1e-9 * std::abs(got->lambda));
    EXPECT_LT((got->left.transpose() * a - got->lambda * got->left.transpose()).norm(),
              1e-9 * std::abs(got->lambda) * got->left.norm());
    EXPECT_NEAR(std::abs(Cx(got->left.transpose() * got->right) - 1.0), 0.0, 1e-12);
  }
  // Every complex eigenvalue comes with its conjugate.
  for (const Mode& m : near.modes) {
    if (m.lambda.imag() == 0.0) continue;
    EXPECT_TRUE(std::any_of(near.modes.begin(), near.modes.end(),
                            [&](const Mode& c) { return c.lambda == std::conj(m.lambda); }));
  }
}

// Several shifts: the union of what each finds, an eigenvalue found twice listed once.
TEST(SmallSignalSparse, ShiftsMergeWithoutDuplicates) {
  const std::vector<double> y = chain_point(), yp(y.size(), 0.0);
  const DaeView d = chain_dae(true);
  const SparseJacobians sj = sparse_jacobians(d, y, yp);
  const EigenAnalysis one = eigen_near(sj, Cx(0.0, 0.5), 3);
  const EigenAnalysis both = eigen_near_shifts(sj, {Cx(0.0, 0.5), Cx(0.0, 0.51)}, 3);
  EXPECT_EQ(both.modes.size(), one.modes.size());  // the same three pairs near both shifts
  for (std::size_t i = 0; i + 1 < both.modes.size(); ++i)
    EXPECT_GT(std::abs(both.modes[i].lambda - both.modes[i + 1].lambda), 1e-9);
}

// 0 = (z − 1)² at z = 1 on the sparse path: KLU meets a zero pivot; the error names z.
TEST(SmallSignalSparse, SingularAlgebraicJacobianIsANumericalError) {
  DaeView d;
  d.n = 2;
  d.differential = {1.0, 0.0};
  d.names = {"x", "loop.z"};
  d.pattern = {{0}, {0, 1}};
  d.describe = [](const double*) { return std::string("the test's state"); };
  d.residual = [](const double* y, const double* yp, double* r) {
    r[0] = yp[0] + y[0] - y[1];
    r[1] = (y[1] - 1.0) * (y[1] - 1.0);
    return true;
  };
  const SparseJacobians sj = sparse_jacobians(d, {1.0, 1.0}, {0.0, 0.0});
  // The shift-and-invert path checks it too, without forming A.
  EXPECT_THROW(check_sparse_blocks(d, sj, {1.0, 1.0}), NumericalError);
  try {
    reduce_sparse(d, sj, {1.0, 1.0});
    ADD_FAILURE() << "a singular g_y accepted";
  } catch (const NumericalError& e) {
    EXPECT_EQ(e.kind(), NumericalError::Kind::kNoSolution);
    const std::string what = e.what();
    EXPECT_NE(what.find("singular"), std::string::npos) << what;
    EXPECT_NE(what.find("loop.z"), std::string::npos) << what;
  }
}

// A nearly singular g_y (pivot 1e-17 of 1: KLU factorises it) is refused by the condition
// estimate, as the dense path refuses it.
TEST(SmallSignalSparse, NearlySingularAlgebraicJacobianIsANumericalError) {
  DaeView d;
  d.n = 3;
  d.differential = {1.0, 0.0, 0.0};
  d.names = {"x", "a.z1", "a.z2"};
  d.pattern = {{0, 1}, {0, 1, 2}, {1, 2}};
  d.residual = [](const double* y, const double* yp, double* r) {
    r[0] = yp[0] + y[0] - y[1];
    r[1] = y[1] + y[2] - y[0];
    r[2] = y[1] + (1.0 + 1e-17) * y[2];
    return true;
  };
  const SparseJacobians sj = sparse_jacobians(d, {0.0, 0.0, 0.0}, {0.0, 0.0, 0.0});
  EXPECT_THROW(reduce_sparse(d, sj, {0.0, 0.0, 0.0}), NumericalError);
  EXPECT_THROW(check_sparse_blocks(d, sj, {0.0, 0.0, 0.0}), NumericalError);
}

}  // namespace
}  // namespace ibrsim
