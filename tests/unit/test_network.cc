#include <algorithm>
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "network/network.h"
#include "network/thevenin.h"
#include "network/three_phase.h"

namespace ibrsim {
namespace {

// The Fig. 1 network: grid source at "load" behind z_g, load z_l, branch z_c to "pcc".
Network fig1(double u_g, Complex z_g, Complex z_l, Complex z_c) {
  Network n;
  const auto load = n.add_bus("load");
  const auto pcc = n.add_bus("pcc");
  n.sources.push_back({"grid", load, u_g, z_g});
  n.shunts.push_back({"zl", load, z_l});
  n.branches.push_back({"zc", load, pcc, z_c, 0.0});
  return n;
}

TEST(Thevenin, ReproducesThePapersFig6Figures) {
  // SPEC.md §2: U_g = 1.1, Z_g = j0.2, Z_c = j0.2, Z_l = 0.495 + j0.0495
  //   -> U'_g = 0.9214 − j0.3544, Z_eq = 0.0644 + j0.3675 (paper's rounding).
  const Network n = fig1(1.1, {0, 0.2}, {0.495, 0.0495}, {0, 0.2});
  const Thevenin t = thevenin_at(n, *n.find_bus("pcc"));
  EXPECT_NEAR(t.u_pu.real(), 0.9214, 5e-5);
  EXPECT_NEAR(t.u_pu.imag(), -0.3544, 5e-5);
  EXPECT_NEAR(t.z_pu.real(), 0.0644, 5e-5);
  EXPECT_NEAR(t.z_pu.imag(), 0.3675, 5e-5);
  // Eq. (3) in closed form.
  const Complex zg{0, 0.2}, zl{0.495, 0.0495}, zc{0, 0.2};
  EXPECT_NEAR(std::abs(t.u_pu - 1.1 * zl / (zg + zl)), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(t.z_pu - (zg * zl / (zg + zl) + zc)), 0.0, 1e-12);
}

TEST(Thevenin, BoltedFaultAtTheLoadBusLeavesOnlyZc) {
  const Network n = fig1(1.03, {0, 0.1}, {0.495, 0.0495}, {0.1, 0.1});
  const Thevenin t = thevenin_at(n, *n.find_bus("pcc"), {{"f", *n.find_bus("load"), 0.0}});
  EXPECT_NEAR(std::abs(t.u_pu), 0.0, 1e-15);
  EXPECT_NEAR(std::abs(t.z_pu - Complex(0.1, 0.1)), 0.0, 1e-15);
}

TEST(Thevenin, ImpedanceFaultDividesTheSource) {
  // Fault z_f at the load bus: U'_g = U_g·(Z_l∥Z_f)/(Z_g + Z_l∥Z_f).
  const Network n = fig1(1.2, {0, 0.12}, {0.5, 0.05}, {0, 0.12});
  const Complex zf{10.0 / 529.0, 0.0};
  const Thevenin t = thevenin_at(n, *n.find_bus("pcc"), {{"f", 0, zf}});
  const Complex zp = 1.0 / (1.0 / Complex(0.5, 0.05) + 1.0 / zf);
  EXPECT_NEAR(std::abs(t.u_pu - 1.2 * zp / (Complex(0, 0.12) + zp)), 0.0, 1e-12);
  EXPECT_NEAR(
      std::abs(t.z_pu - (Complex(0, 0.12) * zp / (Complex(0, 0.12) + zp) + Complex(0, 0.12))), 0.0,
      1e-12);
}

TEST(Thevenin, IdealSourceFixesItsBus) {
  Network n;
  const auto a = n.add_bus("a"), b = n.add_bus("b");
  n.sources.push_back({"inf", a, std::polar(1.0, 0.1), 0.0});
  n.branches.push_back({"l", a, b, {0.01, 0.1}, 0.0});
  const Thevenin t = thevenin_at(n, b);
  EXPECT_NEAR(std::abs(t.u_pu - std::polar(1.0, 0.1)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(t.z_pu - Complex(0.01, 0.1)), 0.0, 1e-14);
  const Thevenin ta = thevenin_at(n, a);
  EXPECT_EQ(ta.z_pu, Complex(0.0, 0.0));
}

// A ladder of 3 000 sections (series z, shunt z_sh at every bus) behind an ideal source: its
// Thevenin impedance by the ladder recursion z_k = z + (z_{k-1} ∥ z_sh), computed here apart.
TEST(Network, ThreeThousandBusLadderEqualsItsRecursion) {
  const int n = 3000;
  const Complex z(0.001, 0.01), z_sh(50.0, 20.0);
  Network net;
  net.add_bus("b0");
  net.sources.push_back({"grid", 0, Complex(1.0, 0.0), Complex(0.0, 0.0)});
  auto named = [](char prefix, int k) {
    std::string name(1, prefix);
    name += std::to_string(k);
    return name;
  };
  for (int k = 1; k <= n; ++k) {
    net.add_bus(named('b', k));
    net.branches.push_back(
        {named('l', k), static_cast<std::size_t>(k - 1), static_cast<std::size_t>(k), z, 0.0});
    net.shunts.push_back({named('s', k), static_cast<std::size_t>(k), z_sh});
  }
  Complex z_th = 0.0, u_th = 1.0;  // seen from bus k, with the sections beyond it removed
  for (int k = 1; k <= n; ++k) {
    // Thevenin of (source behind z_th) + z, then loaded by z_sh at bus k.
    const Complex zs = z_th + z;
    u_th = u_th * z_sh / (zs + z_sh);
    z_th = zs * z_sh / (zs + z_sh);
  }
  const Thevenin th = thevenin_at(net, static_cast<std::size_t>(n));
  EXPECT_LT(std::abs(th.z_pu - z_th), 1e-10 * std::abs(z_th));
  EXPECT_LT(std::abs(th.u_pu - u_th), 1e-10);
}

TEST(Network, PiBranchAdmittanceMatrix) {
  Network n;
  n.add_bus("a");
  n.add_bus("b");
  n.branches.push_back({"l", 0, 1, {0.0, 0.5}, 0.2});
  const Eigen::MatrixXcd y = Eigen::MatrixXcd(admittance_matrix(n));
  // y_series = 1/j0.5 = −j2; half charging j0.1 at each end.
  EXPECT_NEAR(std::abs(y(0, 0) - Complex(0, -1.9)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(y(1, 1) - Complex(0, -1.9)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(y(0, 1) - Complex(0, 2.0)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(y(1, 0) - Complex(0, 2.0)), 0.0, 1e-14);
}

// MATPOWER's tap model (network.h Branch), by hand: z = j0.5 (y_s = −j2), b = 0.2 (j0.1 at
// each end of the pi section), tap 2: Y_ff = (−j2 + j0.1)/4 = −j0.475, Y_tt = −j1.9.
Eigen::MatrixXcd tap_branch_y(double shift_deg) {
  Network n;
  n.add_bus("a");
  n.add_bus("b");
  Branch br{"t", 0, 1, {0.0, 0.5}, 0.2};
  br.tap_ratio = 2.0;
  br.shift_deg = shift_deg;
  n.branches.push_back(br);
  return Eigen::MatrixXcd(admittance_matrix(n));
}

TEST(Network, OffNominalTapAdmittanceEntries) {
  const Eigen::MatrixXcd y = tap_branch_y(0.0);
  // Y_ft = Y_tf = j2/2 = j1.
  EXPECT_NEAR(std::abs(y(0, 0) - Complex(0, -0.475)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(y(0, 1) - Complex(0, 1.0)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(y(1, 0) - Complex(0, 1.0)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(y(1, 1) - Complex(0, -1.9)), 0.0, 1e-14);
  Branch plain{"l", 0, 1, {0.0, 0.5}, 0.2};
  EXPECT_FALSE(has_tap(plain));
  plain.shift_deg = 1.0;
  EXPECT_TRUE(has_tap(plain));
}

TEST(Network, PhaseShifterAdmittanceIsNotSymmetric) {
  // θ = 90°, τ = 2j: Y_ft = −y_s/conj(τ) = j2/(−2j) = −1, Y_tf = −y_s/τ = j2/(2j) = 1; the
  // diagonal as without the shift.
  const Eigen::MatrixXcd y = tap_branch_y(90.0);
  EXPECT_NEAR(std::abs(y(0, 0) - Complex(0, -0.475)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(y(0, 1) - Complex(-1.0, 0.0)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(y(1, 0) - Complex(1.0, 0.0)), 0.0, 1e-14);
  EXPECT_NEAR(std::abs(y(1, 1) - Complex(0, -1.9)), 0.0, 1e-14);
}

// The Kron reduction does not assume a symmetric Y: across a phase shifter the transfer
// impedances differ (Z_ab ≠ Z_ba), and the port equivalent equals the dense inverse.
TEST(Network, KronReductionAcrossAPhaseShifter) {
  Network n;
  const auto a = n.add_bus("a"), b = n.add_bus("b"), c = n.add_bus("c");
  n.sources.push_back({"s", a, 1.0, {0.01, 0.1}});
  Branch ps{"ps", a, b, {0.005, 0.2}, 0.05};
  ps.tap_ratio = 1.05;
  ps.shift_deg = 20.0;
  n.branches.push_back(ps);
  n.branches.push_back({"l", b, c, {0.02, 0.3}, 0.0});
  n.shunts.push_back({"ld", c, {1.0, 0.2}});
  const PortEquivalent eq = reduce_to_ports(n, {a, c});
  const Eigen::MatrixXcd z = Eigen::MatrixXcd(admittance_matrix(n)).inverse();
  EXPECT_NEAR(std::abs(eq.z(0, 1) - z(a, c)), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(eq.z(1, 0) - z(c, a)), 0.0, 1e-12);
  EXPECT_GT(std::abs(eq.z(0, 1) - eq.z(1, 0)), 0.1 * std::abs(eq.z(0, 1)));
  Eigen::VectorXcd inj = Eigen::VectorXcd::Zero(3);
  inj(a) = 1.0 / Complex(0.01, 0.1);
  const Eigen::VectorXcd v = z * inj;
  EXPECT_NEAR(std::abs(eq.u_open(0) - v(a)), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(eq.u_open(1) - v(c)), 0.0, 1e-12);
}

TEST(Network, TrippingOneOfTwoParallelLinesDoublesTheirImpedance) {
  Network n;
  const auto a = n.add_bus("a"), b = n.add_bus("b");
  n.sources.push_back({"s", a, 1.0, {0.0, 0.1}});
  n.branches.push_back({"l1", a, b, {0.02, 0.3}, 0.0});
  n.branches.push_back({"l2", a, b, {0.02, 0.3}, 0.0});
  // Both: j0.1 + (0.02 + j0.3)/2; without l2: j0.1 + 0.02 + j0.3.
  EXPECT_NEAR(std::abs(thevenin_at(n, b).z_pu - Complex(0.01, 0.25)), 0.0, 1e-14);
  const Network one = without_branches(n, {1});
  ASSERT_EQ(one.branches.size(), 1u);
  EXPECT_EQ(one.branches[0].name, "l1");
  EXPECT_NEAR(std::abs(thevenin_at(one, b).z_pu - Complex(0.02, 0.4)), 0.0, 1e-14);
  EXPECT_EQ(islands(without_branches(n, {0, 1})).size(), 2u);
}

TEST(Network, LineChargingRaisesTheOpenEndVoltage) {
  // Ferranti effect: a source behind z_s feeding an open pi line: V_b = V_a / (1 − X·B/2).
  Network n;
  const auto a = n.add_bus("a"), b = n.add_bus("b");
  n.sources.push_back({"s", a, 1.0, 0.0});
  n.branches.push_back({"l", a, b, {0.0, 0.2}, 0.4});
  const Thevenin t = thevenin_at(n, b);
  EXPECT_NEAR(t.u_pu.real(), 1.0 / (1.0 - 0.2 * 0.2), 1e-12);
}

TEST(Network, MultiPortEquivalentIsReciprocal) {
  Network n;
  const auto a = n.add_bus("a"), b = n.add_bus("b"), c = n.add_bus("c");
  n.sources.push_back({"s", a, 1.0, {0, 0.1}});
  n.branches.push_back({"ab", a, b, {0.01, 0.1}, 0.02});
  n.branches.push_back({"bc", b, c, {0.02, 0.2}, 0.0});
  n.branches.push_back({"ac", a, c, {0.03, 0.15}, 0.0});
  n.shunts.push_back({"l", c, {1.0, 0.3}});
  const PortEquivalent eq = reduce_to_ports(n, {b, c});
  EXPECT_NEAR(std::abs(eq.z(0, 1) - eq.z(1, 0)), 0.0, 1e-13);
  // The single-port Thevenin is the diagonal of the multi-port one.
  const Thevenin tb = thevenin_at(n, b);
  EXPECT_NEAR(std::abs(tb.z_pu - eq.z(0, 0)), 0.0, 1e-13);
  EXPECT_NEAR(std::abs(tb.u_pu - eq.u_open(0)), 0.0, 1e-13);
}

TEST(Network, IslandsAndSingularNetworks) {
  Network n;
  n.add_bus("a");
  n.add_bus("b");
  n.add_bus("c");
  n.branches.push_back({"ab", 0, 1, {0, 0.1}, 0.0});
  EXPECT_EQ(islands(n).size(), 2u);
  // No source and no shunt: nothing ties the voltages down.
  EXPECT_THROW(thevenin_at(n, 1), InputError);
}

// A frame advanced by multiplication (the EMT grid sources' e^{jω0t}, and turning backwards)
// stays within 1e-13 of the exact rotation over 1 s of 20 µs steps at 60 Hz (the exact angle in
// long double; a double's ω0·t itself is rounded by up to 6e-14 there); an odd step is resynced.
TEST(RotatingFrame, StaysOnTheExactRotation) {
  const double w0 = 2.0 * kPi * 60.0, h = 20e-6;
  for (const double sign : {1.0, -1.0}) {
    RotatingFrame f;
    f.reset(sign * w0, h, 0.0, 0.0);
    double worst = 0.0, t = 0.0;
    const auto exact = [&](double at) {
      const long double a = static_cast<long double>(sign * w0) * static_cast<long double>(at);
      return Complex(static_cast<double>(std::cos(a)), static_cast<double>(std::sin(a)));
    };
    for (int n = 1; n <= 50000; ++n) {
      t = static_cast<double>(n) * h;
      worst = std::max(worst, std::abs(f.advance(t, 0.0) - exact(t)));
    }
    EXPECT_LT(worst, 1e-13) << sign;
    EXPECT_GT(worst, 1e-17) << sign;  // the recurrence, not a sincos every step
    const double odd = t + 0.37 * h;
    EXPECT_EQ(f.advance(odd, 0.0), unit_phasor(sign * w0 * odd)) << sign;
  }
}

}  // namespace
}  // namespace ibrsim
