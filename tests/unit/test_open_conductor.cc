// Issue #26 item 1: open conductors in the RMS engine's sequence networks
// (network/sequence_network.h, "Open conductors" in docs/MODEL.md §16): the series impedance
// Z_s1 of one and two poles open against the closed forms of two Thevenin sources joined by a
// line, and the whole interconnection (the break at the branch's from end, the line's charging on
// the branch side, a load) against a brute-force phase-domain nodal solution.
#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "core/complex.h"
#include "network/network.h"
#include "network/sequence_network.h"

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);

// Source s: E_s behind z1, z2, z0; source r: E_r behind its own; a line s -> r (z1, z0, b, b0);
// a grounded-wye load at r.
const Complex kEs = 1.0, kEr = std::polar(0.95, -0.35);
const Complex kZs1{0.01, 0.10}, kZs2{0.015, 0.12}, kZs0{0.02, 0.25};
const Complex kZr1{0.02, 0.20}, kZr2{0.025, 0.18}, kZr0{0.01, 0.40};
const Complex kZl1{0.02, 0.15}, kZl0{0.06, 0.45};
const Complex kZload{1.0, 0.3};

Network two_sources(double b, double b0, bool load) {
  Network n;
  const auto s = n.add_bus("s");
  const auto r = n.add_bus("r");
  Source es{"es", s, kEs, kZs1};
  es.z2_pu = kZs2;
  es.z0_pu = kZs0;
  Source er{"er", r, kEr, kZr1};
  er.z2_pu = kZr2;
  er.z0_pu = kZr0;
  n.sources = {es, er};
  Branch br{"l", s, r, kZl1, b};
  br.z0_pu = kZl0;
  br.b0_pu = b0;
  n.branches.push_back(br);
  if (load) n.shunts.push_back({"ld", r, kZload});
  return n;
}

// The six types: the open poles and the shape (the open pole, or the closed one of two).
struct Type {
  std::string name;
  std::array<bool, 3> open;
  OpenConductorShape shape;
};
const std::vector<Type> kTypes = {
    {"open_a", {true, false, false}, {false, 0}}, {"open_b", {false, true, false}, {false, 1}},
    {"open_c", {false, false, true}, {false, 2}}, {"open_bc", {false, true, true}, {true, 0}},
    {"open_ca", {true, false, true}, {true, 1}},  {"open_ab", {true, true, false}, {true, 2}}};

using M3 = Eigen::Matrix3cd;
// abc = A·(x0, x1, x2) (SPEC.md §2b).
M3 fortescue() {
  M3 a;
  const Complex a2 = kA * kA;
  a << 1.0, 1.0, 1.0, 1.0, a2, kA, 1.0, kA, a2;
  return a;
}
M3 phase_matrix(Complex x0, Complex x1, Complex x2) {
  const M3 a = fortescue();
  Eigen::Vector3cd d(x0, x1, x2);
  return a * d.asDiagonal() * a.inverse();
}
Eigen::Vector3cd sequences(const Eigen::Vector3cd& abc) {
  return fortescue().inverse() * abc;  // (x0, x1, x2)
}

// The positive-sequence network with the break solved by nodal analysis: the voltages of s and r.
std::array<Complex, 2> positive_sequence(const Network& net, std::optional<Complex> z_s1) {
  const Network pos = with_break(net, 0, z_s1);
  const Eigen::MatrixXcd y = Eigen::MatrixXcd(admittance_matrix(pos));
  Eigen::VectorXcd i = Eigen::VectorXcd::Zero(y.rows());
  for (const Source& src : pos.sources)
    i(static_cast<Eigen::Index>(src.bus)) += src.u_pu / src.z_pu;
  const Eigen::VectorXcd v = y.fullPivLu().solve(i);
  return {v(0), v(1)};
}

// The phase domain: nodes s (0-2), F' (3-5), r (6-8); a closed pole joins F' to s.
struct PhaseSolution {
  Eigen::Vector3cd v_s, v_r, i_pole;
};
PhaseSolution phase_domain(const Network& net, const std::array<bool, 3>& open) {
  const Branch& br = net.branches[0];
  auto node = [&](int bus, int k) {
    return bus == 1 && !open[static_cast<std::size_t>(k)] ? k : 3 * bus + k;
  };
  Eigen::MatrixXcd y = Eigen::MatrixXcd::Zero(9, 9);
  Eigen::VectorXcd rhs = Eigen::VectorXcd::Zero(9);
  auto stamp = [&](int bus_a, int bus_b, const M3& ya) {  // bus_b < 0: to ground
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        y(node(bus_a, i), node(bus_a, j)) += ya(i, j);
        if (bus_b < 0) continue;
        y(node(bus_b, i), node(bus_b, j)) += ya(i, j);
        y(node(bus_a, i), node(bus_b, j)) -= ya(i, j);
        y(node(bus_b, i), node(bus_a, j)) -= ya(i, j);
      }
  };
  const int s = 0, fp = 1, r = 2;
  for (const Source& src : net.sources) {
    const M3 ys = phase_matrix(*src.z0_pu, src.z_pu, *src.z2_pu).inverse();
    const int bus = src.bus == 0 ? s : r;
    stamp(bus, -1, ys);
    const Eigen::Vector3cd e(src.u_pu, kA * kA * src.u_pu, kA * src.u_pu);
    const Eigen::Vector3cd inj = ys * e;
    for (int k = 0; k < 3; ++k) rhs(node(bus, k)) += inj(k);
  }
  for (const Shunt& sh : net.shunts) stamp(r, -1, M3::Identity() / sh.z_pu);
  const M3 yl = phase_matrix(*br.z0_pu, br.z_pu, br.z_pu).inverse();
  const M3 yc = Complex(0.0, 0.5) * phase_matrix(*br.b0_pu, br.b_pu, br.b_pu);
  stamp(fp, r, yl);
  stamp(fp, -1, yc);
  stamp(r, -1, yc);
  for (int k = 0; k < 3; ++k)
    if (!open[static_cast<std::size_t>(k)]) y(3 + k, 3 + k) = 1.0;  // merged into s: unused
  const Eigen::VectorXcd v = y.fullPivLu().solve(rhs);
  PhaseSolution out;
  Eigen::Vector3cd v_fp;
  for (int k = 0; k < 3; ++k) {
    out.v_s(k) = v(node(s, k));
    out.v_r(k) = v(node(r, k));
    v_fp(k) = v(node(fp, k));
  }
  const Eigen::Vector3cd into_branch = yl * (v_fp - out.v_r) + yc * v_fp;
  for (int k = 0; k < 3; ++k)
    out.i_pole(k) = open[static_cast<std::size_t>(k)] ? 0.0 : into_branch(k);
  return out;
}

TEST(OpenConductor, SeriesImpedanceOfOneAndTwoPolesOpenAgainstTheClosedForms) {
  // Two sources and a line without charging: across the break each sequence sees the loop
  // Z' = z_s + z_l + z_r, the positive one the driving voltage E_s − E_r.
  const Network net = two_sources(0.0, 0.0, false);
  const Complex z1 = kZs1 + kZl1 + kZr1, z2 = kZs2 + kZl1 + kZr2, z0 = kZs0 + kZl0 + kZr0;
  for (const Type& t : kTypes) {
    const BreakSequenceEquivalent eq =
        break_sequence_equivalent(with_break(net, 0, std::nullopt), 0, 2, t.shape, {});
    ASSERT_TRUE(eq.z_s1) << t.name;
    EXPECT_LT(std::abs(eq.z2() - z2), 1e-12) << t.name;
    EXPECT_LT(std::abs(eq.z0() - z0), 1e-12) << t.name;
    const Complex zs1 = t.shape.two_poles ? z2 + z0 : z2 * z0 / (z2 + z0);
    EXPECT_LT(std::abs(*eq.z_s1 - zs1), 1e-12) << t.name;
    const auto [vs, vr] = positive_sequence(net, eq.z_s1);
    const BreakSequenceSolution sol =
        solve_break_sequences(eq, break_positive_sequence(net.branches[0], eq.z_s1, vs, vr));
    // Hand formulas, about the symmetric phase k (X1' = a^-k·X1, X2' = a^k·X2).
    const Complex rot = std::pow(kA, t.shape.phase);
    const Complex i1 = (kEs - kEr) / (z1 + zs1), i1r = std::conj(rot) * i1;
    const Complex i2r = t.shape.two_poles ? i1r : -i1r * z0 / (z2 + z0);
    const Complex i0r = t.shape.two_poles ? i1r : -i1r * z2 / (z2 + z0);
    EXPECT_LT(std::abs(sol.i1 - i1), 1e-3 * std::abs(i1)) << t.name;
    EXPECT_LT(std::abs(sol.i2 - std::conj(rot) * i2r), 1e-3 * std::abs(i1)) << t.name;
    EXPECT_LT(std::abs(sol.i0 - i0r), 1e-3 * std::abs(i1)) << t.name;
    // The open poles carry nothing.
    for (std::size_t k = 0; k < 3; ++k)
      if (t.open[k]) {
        EXPECT_LT(std::abs(sol.i_abc[k]), 1e-12) << t.name << " pole " << k;
      }
  }
}

TEST(OpenConductor, SequenceSolutionEqualsThePhaseDomainSolution) {
  // With the line's charging (b0 < b) on the branch side of the break and a load at r.
  const Network net = two_sources(0.3, 0.18, true);
  for (const Type& t : kTypes) {
    const BreakSequenceEquivalent eq =
        break_sequence_equivalent(with_break(net, 0, std::nullopt), 0, 2, t.shape, {});
    const auto [vs, vr] = positive_sequence(net, eq.z_s1);
    const BreakSequenceSolution sol =
        solve_break_sequences(eq, break_positive_sequence(net.branches[0], eq.z_s1, vs, vr));
    const PhaseSolution ph = phase_domain(net, t.open);
    const double scale = ph.i_pole.cwiseAbs().maxCoeff();
    ASSERT_GT(scale, 0.1) << t.name;
    for (int k = 0; k < 3; ++k)
      EXPECT_LT(std::abs(sol.i_abc[static_cast<std::size_t>(k)] - ph.i_pole(k)), 1e-9 * scale)
          << t.name << " pole " << k;
    const Eigen::Vector3cd ss = sequences(ph.v_s), sr = sequences(ph.v_r);
    EXPECT_LT(std::abs(vs - ss(1)), 1e-9) << t.name;
    EXPECT_LT(std::abs(vr - sr(1)), 1e-9) << t.name;
    EXPECT_LT(std::abs(negative_sequence_voltage(eq, sol, 0) - ss(2)), 1e-9) << t.name;
    EXPECT_LT(std::abs(negative_sequence_voltage(eq, sol, 1) - sr(2)), 1e-9) << t.name;
    EXPECT_LT(std::abs(zero_sequence_voltage(eq, sol, 0) - ss(0)), 1e-9) << t.name;
    EXPECT_LT(std::abs(zero_sequence_voltage(eq, sol, 1) - sr(0)), 1e-9) << t.name;
    // The unbalance is real: V2 at r is not small.
    EXPECT_GT(std::abs(sr(2)), 1e-3) << t.name;
  }
}

TEST(OpenConductor, AnIslandWithoutAZeroSequencePathAcrossTheBreak) {
  // The line's far end has a device that is open in the zero sequence (a motor: y2 only) and
  // nothing else: Z0' is infinite. One pole open: Z_s1 = Z2'; two poles open: no current, and
  // the far side's neutral shifts by the break's zero-sequence voltage.
  Network net = two_sources(0.0, 0.0, false);
  net.sources.pop_back();
  DeviceSequenceShunts d;
  d.y2.assign(2, 0.0);
  d.y0.assign(2, 0.0);
  d.y2[1] = 1.0 / kZload;
  const Network broken = with_break(net, 0, std::nullopt);
  const BreakSequenceEquivalent one = break_sequence_equivalent(broken, 0, 2, {false, 0}, d);
  EXPECT_TRUE(one.zero.open);
  EXPECT_FALSE(one.neg.open);
  EXPECT_LT(std::abs(one.z2() - (kZs2 + kZl1 + kZload)), 1e-12);
  ASSERT_TRUE(one.z_s1);
  EXPECT_LT(std::abs(*one.z_s1 - one.z2()), 1e-12);
  const BreakSequenceSolution s1 =
      solve_break_sequences(one, BreakPositiveSequence{0.5, *one.z_s1 * 0.5});
  EXPECT_LT(std::abs(s1.i0), 1e-15);
  EXPECT_LT(std::abs(s1.i2 + s1.i1), 1e-12);
  // V0 on the floating far side: −v0 (the near side carries no zero-sequence current).
  EXPECT_LT(std::abs(zero_sequence_voltage(one, s1, 1) + s1.v0), 1e-12);
  EXPECT_LT(std::abs(zero_sequence_voltage(one, s1, 0)), 1e-15);
  const BreakSequenceEquivalent two = break_sequence_equivalent(broken, 0, 2, {true, 0}, d);
  EXPECT_FALSE(two.z_s1);
  const BreakPositiveSequence p = break_positive_sequence(net.branches[0], two.z_s1, 1.0, 0.2);
  EXPECT_EQ(p.i1, Complex(0.0));
  EXPECT_LT(std::abs(p.v1 - 0.8), 1e-12);  // F' follows r through the line (no charging)
}

}  // namespace
}  // namespace ibrsim
