// Issue #26 (unbalanced faults), the RMS engine's part: the negative- and zero-sequence networks
// (network/sequence_network.h) against hand-computed impedances, the positive-sequence shunt of
// each fault type, the fault's sequence solution against the closed forms of SPEC.md §2b, and an
// island without a zero-sequence path (Z0 infinite: no line-to-ground current, no singular
// matrix).
#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "core/complex.h"
#include "network/network.h"
#include "network/sequence_network.h"
#include "network/thevenin.h"

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);

// Source E behind zs (z2 = zs2, z0 = zs0) at "s", a line zl (zl0) to "f", a grounded-wye load
// zload at "f".
const Complex kZs{0.01, 0.10}, kZs2{0.015, 0.12}, kZs0{0.02, 0.25};
const Complex kZl{0.02, 0.15}, kZl0{0.06, 0.45}, kZload{1.0, 0.3};

Network circuit(bool with_z0 = true) {
  Network n;
  const auto s = n.add_bus("s");
  const auto f = n.add_bus("f");
  Source src{"grid", s, 1.0, kZs};
  src.z2_pu = kZs2;
  src.z0_pu = kZs0;
  n.sources.push_back(src);
  Branch br{"l", s, f, kZl, 0.0};
  if (with_z0) br.z0_pu = kZl0;
  n.branches.push_back(br);
  n.shunts.push_back({"ld", f, kZload});
  return n;
}

Complex par(Complex a, Complex b) {
  return a * b / (a + b);
}

TEST(SequenceNetwork, DrivingPointAndTransferImpedancesOfEachSequence) {
  const Network n = circuit();
  const std::size_t s = 0, f = 1;
  const SequenceColumn neg = sequence_column(n, Sequence::kNegative, f, {});
  const SequenceColumn zero = sequence_column(n, Sequence::kZero, f, {});
  ASSERT_FALSE(neg.open);
  ASSERT_FALSE(zero.open);
  const Complex z2 = par(kZs2 + kZl, kZload), z0 = par(kZs0 + kZl0, kZload);
  EXPECT_LT(std::abs(neg.driving_point() - z2), 1e-12);
  EXPECT_LT(std::abs(zero.driving_point() - z0), 1e-12);
  // A unit current injected at f raises s by Z(f,f)·zs/(zs + zl): the transfer impedance.
  EXPECT_LT(std::abs(neg.z[s] - z2 * kZs2 / (kZs2 + kZl)), 1e-12);
  EXPECT_LT(std::abs(zero.z[s] - z0 * kZs0 / (kZs0 + kZl0)), 1e-12);
  // The positive sequence is today's Thevenin impedance, for comparison: z2 != z1 here.
  const Complex z1 = thevenin_at(n, f).z_pu;
  EXPECT_LT(std::abs(z1 - par(kZs + kZl, kZload)), 1e-12);
  EXPECT_GT(std::abs(z1 - z2), 1e-3);
}

TEST(SequenceNetwork, LineDefaultsAndDeviceShunts) {
  // Without z0 the line takes 3·z and 0.6·b (defaulted); a transformer keeps z and b.
  Branch line{"l", 0, 1, kZl, 0.2};
  BranchZeroSequence zs = branch_zero_sequence_data(line);
  EXPECT_EQ(zs.z0, 3.0 * kZl);
  EXPECT_DOUBLE_EQ(zs.b0, 0.6 * 0.2);
  EXPECT_TRUE(zs.defaulted);
  Branch xf{"t", 0, 1, kZl, 0.0, 1.05, 0.0};
  zs = branch_zero_sequence_data(xf);
  EXPECT_EQ(zs.z0, kZl);
  EXPECT_FALSE(zs.defaulted);
  const Network n = circuit(false);
  EXPECT_LT(std::abs(sequence_column(n, Sequence::kZero, 1, {}).driving_point() -
                     par(kZs0 + 3.0 * kZl, kZload)),
            1e-12);
  // A device's admittance (a motor at 2 − s, a machine's x2) is a shunt of its sequence only.
  DeviceSequenceShunts d;
  const Complex y2{0.5, -2.0};
  d.y2 = {0.0, y2};
  d.y0 = {0.0, 0.0};
  const Complex z2 = sequence_column(n, Sequence::kNegative, 1, d).driving_point();
  EXPECT_LT(std::abs(1.0 / z2 - (1.0 / (kZs2 + kZl) + 1.0 / kZload + y2)), 1e-10);
  EXPECT_LT(std::abs(sequence_column(n, Sequence::kZero, 1, d).driving_point() -
                     par(kZs0 + 3.0 * kZl, kZload)),
            1e-12);
  // A bolted shunt (an applied three-phase fault) grounds its bus in that sequence.
  const SequenceColumn g = sequence_column(n, Sequence::kNegative, 1, {}, {{"f", 1, 0.0}});
  EXPECT_FALSE(g.open);
  EXPECT_EQ(g.driving_point(), Complex(0.0));
}

TEST(SequenceNetwork, NegativeSequenceSeesAPhaseShifterTurnTheOtherWay) {
  // A source behind a lossless phase shifter of 30° (τ:1 at s) and a load at f: a unit current
  // injected at f gives V_s/V_f = (y/conj(τ'))/(y_s + y), τ' the sequence's ratio: e^{+j30°}·½
  // in the positive sequence (V_from leads), e^{−j30°}·½ in the negative, ½ in the zero.
  Network n;
  const auto s = n.add_bus("s"), f = n.add_bus("f");
  n.sources.push_back({"grid", s, 1.0, {0.0, 0.1}});
  n.branches.push_back({"t", s, f, {0.0, 0.1}, 0.0, 1.0, 30.0});
  n.shunts.push_back({"ld", f, {1.0, 0.0}});
  const SequenceColumn neg = sequence_column(n, Sequence::kNegative, f, {});
  EXPECT_LT(std::abs(neg.z[s] / neg.z[f] - std::polar(0.5, deg_to_rad(-30.0))), 1e-12);
  const SequenceColumn zero = sequence_column(n, Sequence::kZero, f, {});
  EXPECT_LT(std::abs(zero.z[s] / zero.z[f] - 0.5), 1e-12);  // no shift in the zero sequence
}

TEST(SequenceNetwork, PositiveSequenceShuntOfEachType) {
  using Kind = UnbalancedFaultShape::Kind;
  const Complex z2{0.02, 0.2}, z0{0.05, 0.6}, z{0.01, 0.02}, zg{0.3, 0.0};
  EXPECT_EQ(*positive_sequence_shunt({Kind::kLineToGround, 0, z, zg}, z2, z0),
            z2 + z0 + 3.0 * z + 3.0 * zg);
  EXPECT_EQ(*positive_sequence_shunt({Kind::kLineToLine, 1, z, zg}, z2, z0), z2 + 2.0 * z);
  EXPECT_LT(std::abs(*positive_sequence_shunt({Kind::kTwoLinesToGround, 2, z, zg}, z2, z0) -
                     (z + par(z2 + z, z0 + z + 3.0 * zg))),
            1e-15);
  // No zero-sequence path: a line-to-ground fault is open, two lines to ground is line to line.
  const Complex inf{std::numeric_limits<double>::infinity(), 0.0};
  EXPECT_FALSE(positive_sequence_shunt({Kind::kLineToGround, 0, z, zg}, z2, inf));
  EXPECT_LT(std::abs(*positive_sequence_shunt({Kind::kTwoLinesToGround, 0, z, zg}, z2, inf) -
                     (z2 + 2.0 * z)),
            1e-15);
}

// The closed forms (SPEC.md §2b) on a Thevenin bus E, Z1, Z2, Z0: line to ground
// I_a = 3E/(Z1 + Z2 + Z0 + 3Z_f); line to line I_b = −j√3·E/(Z1 + Z2 + 2z); two lines to
// ground I0 = −E·Z2'/(Z1'·(Z2' + Z0') + Z2'·Z0') with Z1' = Z1 + z, Z2' = Z2 + z,
// Z0' = Z0 + z + 3z_g, I2 = −E·Z0'/(...); the other phases by rotation.
TEST(SequenceNetwork, FaultSolutionEqualsTheClosedForms) {
  using Kind = UnbalancedFaultShape::Kind;
  const Network n = circuit();
  const std::size_t f = 1;
  const Thevenin th = thevenin_at(n, f);
  const Complex e = th.u_pu, z1 = th.z_pu;
  const Complex z{0.01, 0.03}, zg{0.05, 0.1};
  for (int phase = 0; phase < 3; ++phase) {
    for (Kind kind : {Kind::kLineToGround, Kind::kLineToLine, Kind::kTwoLinesToGround}) {
      const UnbalancedFaultShape shape{kind, phase, z, zg};
      const FaultSequenceEquivalent eq = fault_sequence_equivalent(n, f, shape, {});
      const Complex z2 = eq.z2(), z0 = eq.z0();
      // The positive-sequence network with the shunt Z_f1: V1 at the fault bus.
      const Complex v1 = e * *eq.z_f1 / (z1 + *eq.z_f1);
      const FaultSequenceSolution sol = solve_fault_sequences(eq, v1);
      // The closed form in the frame of the symmetric phase, rotated back to phase order.
      std::array<Complex, 3> want{};
      if (kind == Kind::kLineToGround) {
        want = {3.0 * e / (z1 + z2 + z0 + 3.0 * (z + zg)), 0.0, 0.0};
      } else if (kind == Kind::kLineToLine) {
        const Complex ib = Complex(0.0, -std::sqrt(3.0)) * e / (z1 + z2 + 2.0 * z);
        want = {0.0, ib, -ib};
      } else {
        const Complex a1 = z1 + z, a2 = z2 + z, a0 = z0 + z + 3.0 * zg;
        const Complex den = a1 * (a2 + a0) + a2 * a0;
        const Complex i1 = e * (a2 + a0) / den, i2 = -e * a0 / den, i0 = -e * a2 / den;
        const auto p = phases_of_sequences(i0, i1, i2);
        want = {0.0, p[1], p[2]};
      }
      // The symmetric phase k plays a: the source seen from it is E·a^{-k}, so phase k + j
      // carries a^{-k}·want[j].
      const Complex rot = std::pow(std::conj(kA), phase);
      for (int j = 0; j < 3; ++j) {
        const Complex got = sol.i_abc[(phase + j) % 3];
        EXPECT_LT(std::abs(got - rot * want[j]), 1e-12 * std::abs(want[0]) + 1e-12)
            << "type " << static_cast<int>(kind) << " phase " << phase << " j " << j;
      }
      // The sequence voltages at the fault bus follow its sequence networks.
      EXPECT_LT(std::abs(sol.v2 + z2 * sol.i2), 1e-12);
      if (kind != Kind::kLineToLine) {
        EXPECT_LT(std::abs(sol.v0 + z0 * sol.i0), 1e-12);
      }
      EXPECT_LT(std::abs(negative_sequence_voltage(eq, sol, f) - sol.v2), 1e-12);
    }
  }
}

// A negative-sequence current source at the fault bus (a converter with a negative-sequence law,
// docs/MODEL.md §16): solve_fault_sequences with the source's e2 and the positive-sequence
// injection fault_source_coupling(eq)·e2 against a brute-force phase-domain solution of the
// same bus (Thevenin E behind Z1, Z2, Z0 as the phase matrix A·diag·A⁻¹, the source's phase
// currents, the fault's phase admittance), for every type and symmetric phase.
TEST(SequenceNetwork, NegativeSequenceSourceAgainstAPhaseDomainSolution) {
  using Kind = UnbalancedFaultShape::Kind;
  using M3 = Eigen::Matrix3cd;
  using V3 = Eigen::Vector3cd;
  const Complex e{1.02, 0.05}, z1{0.01, 0.10}, z2{0.015, 0.12}, z0{0.02, 0.25};
  const Complex z{0.01, 0.03}, zg{0.05, 0.1}, i2s{-0.08, 0.31};
  const Complex a = kA, a2 = kA * kA;
  M3 A;
  A << 1.0, 1.0, 1.0, 1.0, a2, a, 1.0, a, a2;  // phases from (x0, x1, x2)
  const M3 zabc = A * V3(z0, z1, z2).asDiagonal() * A.inverse();
  const V3 e_abc = A * V3(0.0, e, 0.0);
  const V3 src_abc = A * V3(0.0, 0.0, i2s);  // the source's injected phase currents
  for (int phase = 0; phase < 3; ++phase) {
    for (Kind kind : {Kind::kLineToGround, Kind::kLineToLine, Kind::kTwoLinesToGround}) {
      // The fault's phase admittance (currents drawn = Y·V).
      M3 y = M3::Zero();
      const int p = phase, q = (phase + 1) % 3, r = (phase + 2) % 3;
      if (kind == Kind::kLineToGround) {
        y(p, p) = 1.0 / (z + zg);
      } else if (kind == Kind::kLineToLine) {
        const Complex g = 1.0 / (2.0 * z);
        y(q, q) = y(r, r) = g;
        y(q, r) = y(r, q) = -g;
      } else {
        // Phases q, r each through z to the fault point, z_g from it to ground.
        const Complex g = 1.0 / z, k = g * g / (2.0 * g + 1.0 / zg);
        y(q, q) = y(r, r) = g - k;
        y(q, r) = y(r, q) = -k;
      }
      // V = E + Z·(I_src − Y·V).
      const V3 v = (M3::Identity() + zabc * y).lu().solve(e_abc + zabc * src_abc);
      const V3 i_f = y * v;
      const V3 seq = A.inverse() * i_f;  // (I0, I1, I2) into the fault
      const V3 vseq = A.inverse() * v;

      FaultSequenceEquivalent eq;
      eq.shape = {kind, phase, z, zg};
      eq.neg.z = {z2};
      eq.zero.z = {z0};
      eq.z_f1 = positive_sequence_shunt(eq.shape, z2, z0);
      const Complex e2 = z2 * i2s;  // the source's open-circuit V2 at the bus
      // The positive-sequence network: E behind Z1, the shunt Z_f1 and the injection c·e2.
      const Complex c = fault_source_coupling(eq);
      const Complex v1 = (e / z1 + c * e2) / (1.0 / z1 + 1.0 / *eq.z_f1);
      const FaultSequenceSolution sol = solve_fault_sequences(eq, v1, e2);
      const std::string what =
          "type " + std::to_string(static_cast<int>(kind)) + " phase " + std::to_string(phase);
      EXPECT_LT(std::abs(v1 - vseq(1)), 1e-12) << what;
      EXPECT_LT(std::abs(sol.i1 - seq(1)), 1e-12) << what;
      EXPECT_LT(std::abs(sol.i2 - seq(2)), 1e-12) << what;
      EXPECT_LT(std::abs(sol.i0 - seq(0)), 1e-12) << what;
      EXPECT_LT(std::abs(sol.v2 - vseq(2)), 1e-12) << what;
      for (int k = 0; k < 3; ++k) {
        EXPECT_LT(std::abs(sol.i_abc[static_cast<std::size_t>(k)] - i_f(k)), 1e-12) << what;
      }
      if (kind != Kind::kLineToLine) {
        EXPECT_LT(std::abs(sol.v0 - vseq(0)), 1e-12) << what;
      }
      // Without the source the solution is today's.
      const FaultSequenceSolution plain = solve_fault_sequences(eq, v1);
      EXPECT_LT(std::abs(plain.i1 - v1 / *eq.z_f1), 1e-12) << what;
    }
  }
}

TEST(SequenceNetwork, AnIslandWithoutAZeroSequencePathDrawsNoLineToGroundCurrent) {
  // Two buses joined by a line with b0 = 0 and no element to ground in the zero sequence (the
  // devices there are open in it): Z0 is infinite, no singular matrix.
  Network n;
  const auto a = n.add_bus("a"), b = n.add_bus("b");
  Branch br{"l", a, b, {0.0, 0.2}, 0.0};
  br.z0_pu = Complex(0.0, 0.6);
  br.b0_pu = 0.0;
  n.branches.push_back(br);
  DeviceSequenceShunts d;
  d.y2 = {Complex(0.0, -5.0), 0.0};  // a machine's 1/(j·x2) at a
  d.y0 = {0.0, 0.0};
  const SequenceColumn zero = sequence_column(n, Sequence::kZero, b, d);
  EXPECT_TRUE(zero.open);
  EXPECT_TRUE(std::isinf(std::abs(zero.driving_point())));
  EXPECT_LT(std::abs(zero.z[a] - 1.0), 1e-12);  // the island floats as one
  const FaultSequenceEquivalent eq =
      fault_sequence_equivalent(n, b, {UnbalancedFaultShape::Kind::kLineToGround, 0, 0.0, 0.0}, d);
  EXPECT_FALSE(eq.z_f1.has_value());
  const Complex v1{0.95, -0.1};
  const FaultSequenceSolution sol = solve_fault_sequences(eq, v1);
  for (const Complex& i : sol.i_abc) EXPECT_EQ(i, Complex(0.0));
  // The faulted phase is held at ground without current: the neutral shifts by −V1.
  EXPECT_LT(std::abs(sol.v0 + v1), 1e-15);
  EXPECT_LT(std::abs(zero_sequence_voltage(eq, sol, a) + v1), 1e-12);
  // Its negative sequence is grounded through the machine: Z2 finite.
  EXPECT_FALSE(eq.neg.open);
  EXPECT_LT(std::abs(eq.z2() - (Complex(0.0, 0.2) + Complex(0.0, 0.2))), 1e-12);
}

}  // namespace
}  // namespace ibrsim
