// Issue #28, unbalanced part (`ibrsim comply`): the unbalanced dip's impedance lands on the
// retained voltage (closed form through the sequence networks; the RMS engine with the converter
// injecting nothing), and the negative-sequence criterion of IEEE 2800 fails a converter without
// negative-sequence current and passes one with the ieee2800 law.
#include <cmath>
#include <complex>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "analysis/compliance.h"
#include "analysis/compliance_code.h"
#include "io/scenario.h"
#include "network/sequence_network.h"
#include "network/thevenin.h"
#include "studies/comply.h"
#include "studies/simulate.h"

namespace ibrsim {
namespace {

Scenario case1(const std::vector<std::string>& sets = {}) {
  return load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/case1.toml", sets);
}

struct Bus {
  Thevenin th;
  Complex z2, z0;
  std::size_t bus = 0;
};

Bus pcc(const Scenario& s) {
  Bus b;
  b.bus = s.converters.front().bus;
  b.th = thevenin_at(s.network, b.bus);
  b.z2 = sequence_column(s.network, Sequence::kNegative, b.bus, {}).driving_point();
  b.z0 = sequence_column(s.network, Sequence::kZero, b.bus, {}).driving_point();
  return b;
}

// The retained voltage of the dip through the sequence networks of network/sequence_network.h:
// the positive-sequence divider E·Z_f1/(Z1 + Z_f1), then the fault's sequences to phases.
double retained_through_sequences(const Scenario& s, const Bus& b, TestKind kind, Complex z) {
  UnbalancedFaultShape shape;
  shape.kind = kind == TestKind::kLineToGround ? UnbalancedFaultShape::Kind::kLineToGround
                                               : UnbalancedFaultShape::Kind::kLineToLine;
  shape.phase = 0;  // ag: a faulted; bc: a healthy
  shape.z = z;
  const FaultSequenceEquivalent eq = fault_sequence_equivalent(s.network, b.bus, shape, {});
  const Complex v1 = b.th.u_pu * *eq.z_f1 / (b.th.z_pu + *eq.z_f1);
  const FaultSequenceSolution sol = solve_fault_sequences(eq, v1);
  const auto v = phases_of_sequences(sol.v0, v1, sol.v2);
  return kind == TestKind::kLineToGround ? std::abs(v[0]) : std::abs(v[1] - v[2]) / std::sqrt(3.0);
}

TEST(ComplyUnbalanced, TheDipImpedanceGivesTheRetainedVoltageThroughTheSequenceNetworks) {
  const Scenario s = case1();
  const Bus b = pcc(s);
  ASSERT_FALSE(std::isinf(std::abs(b.z0)));
  for (TestKind kind : {TestKind::kLineToGround, TestKind::kLineToLine})
    for (double r : {0.0, 0.2, 0.5, 0.8}) {
      const Complex z =
          unbalanced_dip_impedance(kind, r, std::abs(b.th.u_pu), b.th.z_pu, b.z2, b.z0);
      if (r == 0.0) {
        EXPECT_EQ(std::abs(z), 0.0);
        continue;
      }
      EXPECT_NEAR(retained_through_sequences(s, b, kind, z), r, 1e-12)
          << test_kind_name(kind) << " " << r;
    }
  // Hand values: 3z = ρ(Z1 + Z2 + Z0) and 2z = ρ(Z1 + Z2) with ρ = r/(1 − r).
  const Complex z1(0.1, 0.2), z2(0.1, 0.3), z0(0.2, 0.6);
  const Complex lg = unbalanced_dip_impedance(TestKind::kLineToGround, 0.5, 1.0, z1, z2, z0);
  EXPECT_NEAR(std::abs(lg - Complex(0.4, 1.1) / 3.0), 0.0, 1e-15);
  const Complex ll = unbalanced_dip_impedance(TestKind::kLineToLine, 0.25, 0.5, z1, z2, z0);
  EXPECT_NEAR(std::abs(ll - Complex(0.2, 0.5) / 2.0), 0.0, 1e-15);
}

TEST(ComplyUnbalanced, TheRmsDipLandsOnTheRetainedVoltageWithTheConverterInjectingNothing) {
  // The converter at zero current and without a reactive-current law: the network at no load.
  const Scenario base = case1({"converter.gfl.i_d_ref_pu=0", "converter.gfl.lvrt.strategy=none"});
  const Bus b = pcc(base);
  for (TestKind kind : {TestKind::kLineToGround, TestKind::kLineToLine}) {
    const double r = 0.5;
    const Complex z = unbalanced_dip_impedance(kind, r, std::abs(b.th.u_pu), b.th.z_pu, b.z2, b.z0);
    Scenario s = base;
    FaultParams f;
    f.name = "dip";
    f.bus = b.bus;
    f.type = kind == TestKind::kLineToGround ? FaultType::kAg : FaultType::kBc;
    f.z_pu = z;
    f.start_s = 0.1;
    f.duration_s = 0.2;
    s.faults = {f};
    s.simulation.t_end_s = 0.4;
    s.simulation.output_step_s = 1e-3;
    s.simulation.max_steps = 0;
    SimulateOptions o;
    o.engine = "rms";
    const SimulationResult res = simulate(s, o);
    const std::vector<double> t = res.series.column("t_s");
    // The faulted voltage from the fault's own current: U_a = z·I_a (ag); U_b − U_c = 2z·I_b (bc).
    const Samples ia{t, res.series.column("dip.i_a_pu")}, ib{t, res.series.column("dip.i_b_pu")};
    const Samples i1{t, res.series.column("gfl.i1_pu")};
    const double u_ret = kind == TestKind::kLineToGround
                             ? std::abs(z) * window_mean(ia, 0.2, 0.3)
                             : 2.0 * std::abs(z) * window_mean(ib, 0.2, 0.3) / std::sqrt(3.0);
    EXPECT_LT(window_max(i1, 0.2, 0.3), 1e-3) << "the converter injects";
    EXPECT_NEAR(u_ret, r, 0.005 * r) << test_kind_name(kind);
  }
}

const ComplyCriterion* find(const ComplyTest& t, const std::string& name) {
  for (const auto& c : t.criteria)
    if (c.name == name) return &c;
  return nullptr;
}

// IEEE 2800's negative-sequence phase on every unbalanced test of its battery.
std::vector<const ComplyCriterion*> phases(const ComplyResult& r) {
  std::vector<const ComplyCriterion*> out;
  for (const auto& t : r.tests)
    if (t.kind == "line-to-ground" || t.kind == "line-to-line") {
      out.push_back(find(t, "negative-sequence phase"));
      EXPECT_TRUE(out.back()) << t.name;
    }
  return out;
}

TEST(ComplyUnbalanced, Ieee2800NegativeSequencePhaseFailsWithoutI2AndPassesWithTheIeee2800Law) {
  std::map<std::string, double> rms_rise;  // the negative-sequence rise times in RMS
  for (const char* engine : {"rms", "emt"}) {
    ComplyOptions o;
    o.code = "ieee2800";
    o.engine = engine;
    const ComplyResult none = comply(case1({"converter.gfl.lvrt.negative_sequence=none"}), o);
    const auto fail = phases(none);
    ASSERT_EQ(fail.size(), 2u);
    for (const auto* c : fail) {
      ASSERT_TRUE(c);
      EXPECT_FALSE(c->pass) << engine << " " << c->basis;
      EXPECT_FALSE(c->measured) << engine;  // no I2 at all: no angle
    }
    const ComplyResult law = comply(case1({"converter.gfl.lvrt.negative_sequence=ieee2800",
                                           "converter.gfl.lvrt.negative_sequence_angle_deg=95"}),
                                    o);
    const auto pass = phases(law);
    ASSERT_EQ(pass.size(), 2u);
    for (const auto* c : pass) {
      ASSERT_TRUE(c);
      ASSERT_TRUE(c->measured) << engine;
      EXPECT_TRUE(c->pass) << engine << " " << *c->measured;
      // RMS: the law's angle; EMT: within the engines' 3° agreement on I2's angle
      // (tests/regression/test_unbalanced_cross_engine.cc).
      EXPECT_NEAR(*c->measured, 95.0, std::string(engine) == "rms" ? 0.5 : 3.0) << engine;
    }
    // IEEE 2800's step response of I2 (2.5 cycles to 90 %, settling within 6 cycles): no I2
    // fails both, unmeasured; the ieee2800 law passes both.
    for (const auto& t : none.tests) {
      if (t.kind != "line-to-ground" && t.kind != "line-to-line") continue;
      for (const char* name : {"negative-sequence rise time", "negative-sequence settling time"}) {
        const ComplyCriterion* c = find(t, name);
        ASSERT_TRUE(c) << engine << " " << t.name << " " << name;
        EXPECT_FALSE(c->pass) << engine << " " << t.name << " " << name;
        EXPECT_FALSE(c->measured) << engine << " " << t.name << " " << name;
      }
    }
    // RMS: both pass (I2 at 90 % in 14-18 ms). EMT: both pass too (26-31 ms), the rise later
    // by less than 2.5 cycles (the channel's one-cycle meter, the DDSRF measurement of U2; the
    // averaged model's first dual loop took 52 ms on the line-to-line dip and failed it,
    // docs/COMPLIANCE.md).
    for (const auto& t : law.tests) {
      if (t.kind != "line-to-ground" && t.kind != "line-to-line") continue;
      const ComplyCriterion* rise = find(t, "negative-sequence rise time");
      const ComplyCriterion* settle = find(t, "negative-sequence settling time");
      ASSERT_TRUE(rise && settle) << engine << " " << t.name;
      ASSERT_TRUE(rise->measured && settle->measured) << engine << " " << t.name;
      EXPECT_TRUE(settle->pass) << engine << " " << t.name << " " << *settle->measured;
      EXPECT_GT(*rise->measured, 0.0) << engine << " " << t.name;
      EXPECT_TRUE(rise->pass) << engine << " " << t.name << " " << *rise->measured;
      if (std::string(engine) == "rms") {
        rms_rise[t.name] = *rise->measured;
      } else {
        ASSERT_TRUE(rms_rise.count(t.name)) << t.name;
        EXPECT_GT(*rise->measured, rms_rise[t.name]) << t.name;
        EXPECT_LT(*rise->measured - rms_rise[t.name], 2.5 / 60.0) << t.name;
      }
    }
  }
}

TEST(ComplyUnbalanced, VdeNegativeSequenceCurrentIsKTimesTheRiseOfU2) {
  // VDE-AR-N 4120's k = 2 on both sequences: the vde4120 law with k2 = 2 injects j·2·U2 and
  // passes; without a negative-sequence law the reactive I2 is 0 and fails (k·ΔU2 = 0.26 pu on
  // Case 1's 0.5 pu line-to-ground dip, beyond the −0.1 pu tolerance).
  ComplyOptions o;
  o.code = "vde4120";
  auto current = [&](const std::string& k2) {
    const ComplyResult r = comply(
        case1({"converter.gfl.lvrt.negative_sequence=vde4120", "converter.gfl.lvrt.k2=" + k2}), o);
    for (const auto& t : r.tests)
      if (t.kind == "line-to-ground") {
        const ComplyCriterion* c = find(t, "negative-sequence current");
        EXPECT_TRUE(c);
        return c ? *c : ComplyCriterion{};
      }
    ADD_FAILURE() << "no line-to-ground test";
    return ComplyCriterion{};
  };
  const ComplyCriterion two = current("2");
  EXPECT_TRUE(two.pass) << two.required << " " << two.measured.value_or(-1);
  const ComplyCriterion none = [&] {
    const ComplyResult r = comply(case1({"converter.gfl.lvrt.negative_sequence=none"}), o);
    for (const auto& t : r.tests)
      if (t.kind == "line-to-ground") return *find(t, "negative-sequence current");
    return ComplyCriterion{};
  }();
  EXPECT_FALSE(none.pass) << none.required << " " << none.measured.value_or(-1);
  EXPECT_NEAR(none.measured.value_or(-1), 0.0, 1e-6);
}

}  // namespace
}  // namespace ibrsim
