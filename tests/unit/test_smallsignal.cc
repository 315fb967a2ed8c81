// Issue #27 (small-signal analysis): the linearisation of a semi-explicit DAE with the algebraic
// variables eliminated, and the eigen-analysis (left and right eigenvectors, participation,
// damping and frequency), against hand-computed matrices and closed forms.
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "analysis/smallsignal.h"
#include "core/complex.h"
#include "core/error.h"

namespace ibrsim {
namespace {

// x0' = −x0 + z,  2·x1' = x0 − 4·x1 + z,  0 = z − (x1 − 0.5·x0): with z eliminated
//   x0' = −1.5·x0 + x1,  x1' = 0.25·x0 − 1.5·x1,
// eigenvalues −1.5 ± 0.5. The algebraic variable is listed between the states to check the
// bookkeeping of the partition.
DaeView linear_dae() {
  DaeView d;
  d.n = 3;
  d.differential = {1.0, 0.0, 1.0};
  d.names = {"x0", "z", "x1"};
  d.residual = [](const double* y, const double* yp, double* r) {
    const double x0 = y[0], z = y[1], x1 = y[2];
    r[0] = yp[0] - (-x0 + z);
    r[1] = z - (x1 - 0.5 * x0);
    r[2] = 2.0 * yp[2] - (x0 - 4.0 * x1 + z);
    return true;
  };
  return d;
}

TEST(SmallSignal, EliminatesTheAlgebraicVariable) {
  const Linearisation lin = linearise(linear_dae(), {0.3, -0.1, 0.2}, {0.0, 0.0, 0.0});
  ASSERT_EQ(lin.states, (std::vector<int>{0, 2}));
  ASSERT_EQ(lin.algebraic, (std::vector<int>{1}));
  const double want[2][2] = {{-1.5, 1.0}, {0.25, -1.5}};
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) EXPECT_NEAR(lin.a(i, j), want[i][j], 1e-9) << i << "," << j;
  const EigenAnalysis e = eigen_analysis(lin.a);
  ASSERT_EQ(e.modes.size(), 2u);
  EXPECT_NEAR(e.modes[0].lambda.real(), -1.0, 1e-9);  // sorted: real part descending
  EXPECT_NEAR(e.modes[1].lambda.real(), -2.0, 1e-9);
  EXPECT_EQ(e.modes[0].damping_ratio, 1.0);
}

// A nonlinear DAE at a point off the origin: a pendulum-like swing through an algebraic
// "terminal" variable, x0' = x1, x1' = −sin(x0 − z) − 0.2·x1, 0 = z − 0.5·sin(x0). Its Jacobian
// by hand at x0 = 0.7: z = 0.5·sin 0.7, c = cos(x0 − z); ∂z/∂x0 = 0.5·cos 0.7;
//   A = [[0, 1], [−c·(1 − 0.5·cos 0.7), −0.2]].
TEST(SmallSignal, NonlinearJacobianAtAPoint) {
  DaeView d;
  d.n = 3;
  d.differential = {1.0, 1.0, 0.0};
  d.residual = [](const double* y, const double* yp, double* r) {
    r[0] = yp[0] - y[1];
    r[1] = yp[1] - (-std::sin(y[0] - y[2]) - 0.2 * y[1]);
    r[2] = y[2] - 0.5 * std::sin(y[0]);
    return true;
  };
  const double x0 = 0.7, z = 0.5 * std::sin(x0);
  const Linearisation lin = linearise(d, {x0, 0.0, z}, {0.0, std::sin(x0 - z) * -1.0, 0.0});
  const double c = std::cos(x0 - z);
  EXPECT_NEAR(lin.a(0, 0), 0.0, 1e-9);
  EXPECT_NEAR(lin.a(0, 1), 1.0, 1e-9);
  EXPECT_NEAR(lin.a(1, 0), -c * (1.0 - 0.5 * std::cos(x0)), 1e-9);
  EXPECT_NEAR(lin.a(1, 1), -0.2, 1e-9);
}

// 0 = (z − 1)² at z = 1 has ∂g/∂z = 0: the algebraic variable is not determined by the states
// there, and the linearisation does not exist.
TEST(SmallSignal, SingularAlgebraicJacobianIsANumericalError) {
  DaeView d;
  d.n = 2;
  d.differential = {1.0, 0.0};
  d.names = {"x", "loop.z"};
  d.describe = [](const double*) { return std::string("the test's state"); };
  d.residual = [](const double* y, const double* yp, double* r) {
    r[0] = yp[0] + y[0] - y[1];
    r[1] = (y[1] - 1.0) * (y[1] - 1.0);
    return true;
  };
  try {
    linearise(d, {1.0, 1.0}, {0.0, 0.0});
    ADD_FAILURE() << "a singular g_y accepted";
  } catch (const NumericalError& e) {
    EXPECT_EQ(e.kind(), NumericalError::Kind::kNoSolution);
    const std::string what = e.what();
    EXPECT_NE(what.find("singular"), std::string::npos) << what;
    EXPECT_NE(what.find("loop.z"), std::string::npos) << what;  // the degenerate direction
  }
}

// The damped oscillator x'' + 2ζω·x' + ω²·x = 0 as [[0, 1], [−ω², −2ζω]]: λ = −ζω ± jω√(1−ζ²),
// the frequency ω√(1−ζ²)/2π and the damping ratio ζ; both states participate equally (the
// products v_k·w_k of a 2×2 companion matrix are 1/2 ± j·(something), of equal modulus).
TEST(SmallSignal, OscillatorFrequencyDampingAndParticipation) {
  const double w = 2.0 * kPi * 1.3, zeta = 0.07;
  Eigen::MatrixXd a(2, 2);
  a << 0.0, 1.0, -w * w, -2.0 * zeta * w;
  const EigenAnalysis e = eigen_analysis(a);
  ASSERT_EQ(e.modes.size(), 2u);
  const Mode& m = e.modes[0];
  EXPECT_GT(m.lambda.imag(), 0.0);  // of a pair, the positive imaginary part first
  EXPECT_NEAR(m.lambda.real(), -zeta * w, 1e-12 * w);
  EXPECT_NEAR(m.lambda.imag(), w * std::sqrt(1.0 - zeta * zeta), 1e-12 * w);
  EXPECT_NEAR(m.frequency_hz, 1.3 * std::sqrt(1.0 - zeta * zeta), 1e-12);
  EXPECT_NEAR(m.damping_ratio, zeta, 1e-12);
  EXPECT_NEAR(m.participation[0], 0.5, 1e-12);
  EXPECT_NEAR(m.participation[1], 0.5, 1e-12);
  const std::vector<int> least = least_damped(e, 5);
  ASSERT_EQ(least.size(), 1u);  // one entry per pair
  EXPECT_EQ(least[0], 0);
}

// For any A: A·v = λ·v, wᵀ·A = λ·wᵀ, wᵀ·v = 1, and the participation of each mode sums to 1;
// here for A = S·D·S⁻¹ with a repeated, semisimple eigenvalue (−1 twice), whose eigenvectors
// are only defined up to a basis of the eigenspace, and a complex pair.
TEST(SmallSignal, LeftAndRightEigenvectorsAreBiorthonormal) {
  Eigen::MatrixXd dmat = Eigen::MatrixXd::Zero(5, 5);
  dmat(0, 0) = -1.0;
  dmat(1, 1) = -1.0;
  dmat(2, 2) = -3.0;
  dmat(3, 3) = -0.5;  // the pair −0.5 ± 4j as a real 2×2 block
  dmat(3, 4) = 4.0;
  dmat(4, 3) = -4.0;
  dmat(4, 4) = -0.5;
  Eigen::MatrixXd s(5, 5);
  s << 1, 0.2, 0, 0.3, 0, 0.1, 1, 0.4, 0, 0.2, 0, 0.3, 1, 0.1, 0, 0.5, 0, 0.2, 1, 0.3, 0.1, 0.1, 0,
      0.2, 1;
  const Eigen::MatrixXd a = s * dmat * s.inverse();
  const EigenAnalysis e = eigen_analysis(a);
  ASSERT_EQ(e.modes.size(), 5u);
  const Eigen::MatrixXcd ac = a.cast<std::complex<double>>();
  for (const Mode& m : e.modes) {
    EXPECT_LT((ac * m.right - m.lambda * m.right).norm(), 1e-10) << m.lambda;
    EXPECT_LT((m.left.transpose() * ac - m.lambda * m.left.transpose()).norm(),
              1e-10 * m.left.norm())
        << m.lambda;
    EXPECT_NEAR(std::abs(std::complex<double>(m.left.transpose() * m.right) - 1.0), 0.0, 1e-10);
    double sum = 0.0;
    for (double p : m.participation) sum += p;
    EXPECT_NEAR(sum, 1.0, 1e-12);
    EXPECT_LT(m.condition, 100.0) << m.lambda;  // none is defective
  }
  EXPECT_NEAR(e.modes[0].lambda.real(), -0.5, 1e-10);
  EXPECT_NEAR(e.modes[0].lambda.imag(), 4.0, 1e-10);
}

// Two identical lags in cascade (x1' = −x1, x2' = x1 − x2) make a Jordan block: one
// eigenvector for the double eigenvalue −1, which the condition number shows.
TEST(SmallSignal, DefectiveEigenvalueHasALargeCondition) {
  Eigen::MatrixXd a(2, 2);
  a << -1.0, 0.0, 1.0, -1.0;
  const EigenAnalysis e = eigen_analysis(a);
  EXPECT_GT(e.worst_condition, 1e6);
}

// Zero eigenvalues (an angle without a restoring force) are marked and left out of the
// least-damped list; an unstable real mode (ζ = −1) comes first.
TEST(SmallSignal, ZeroModesAndOrderOfTheLeastDamped) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(4, 4);
  a(0, 0) = 0.0;  // an integrator
  a(1, 1) = 0.3;  // unstable
  a(2, 2) = -5.0;
  a(2, 3) = 2.0;
  a(3, 2) = -2.0;
  a(3, 3) = -5.0;
  const EigenAnalysis e = eigen_analysis(a);
  int zeros = 0;
  for (const Mode& m : e.modes) zeros += m.zero ? 1 : 0;
  EXPECT_EQ(zeros, 1);
  const std::vector<int> least = least_damped(e, 10);
  ASSERT_EQ(least.size(), 2u);
  EXPECT_NEAR(e.modes[static_cast<std::size_t>(least[0])].lambda.real(), 0.3, 1e-12);
  EXPECT_NEAR(e.modes[static_cast<std::size_t>(least[0])].damping_ratio, -1.0, 1e-12);
  EXPECT_NEAR(e.modes[static_cast<std::size_t>(least[1])].damping_ratio, 5.0 / std::sqrt(29.0),
              1e-12);
}

}  // namespace
}  // namespace ibrsim
