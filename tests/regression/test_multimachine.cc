// Synchronous machines in both engines and the paper's Cases 4 and 5 (the modified IEEE 9-bus
// system, issue #11): the steady state equals the power flow, a flat start stays flat, the
// engines agree, a classical machine on an infinite bus swings at the closed-form frequency,
// and the paper's directions.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "common.h"
#include "core/complex.h"
#include "core/error.h"
#include "core/per_unit.h"
#include "devices/gfl_converter/ideal_converter.h"
#include "emt/emt_engine.h"
#include "io/scenario.h"
#include "rms/rms_engine.h"
#include "sim/power_flow_init.h"
#include "studies/analyze.h"
#include "studies/cct.h"
#include "studies/domain_study.h"

namespace ibrsim {
namespace {

using namespace test_support;

// The largest drift of every column named "*.<suffix>" over [0, t_end].
double drift(const SimulationResult& r, const std::string& suffix, double t_end) {
  const auto t = r.series.column("t_s");
  double worst = 0.0;
  for (const auto& c : r.series.columns) {
    if (c.size() < suffix.size() ||
        c.compare(c.size() - suffix.size(), suffix.size(), suffix) != 0 ||
        c.find('.') == std::string::npos)
      continue;
    const auto x = r.series.column(c);
    for (std::size_t i = 0; i < x.size() && t[i] <= t_end; ++i)
      worst = std::max(worst, std::fabs(x[i] - x[0]));
  }
  return worst;
}

double first(const SimulationResult& r, const std::string& col) {
  return r.series.column(col).front();
}

// A fault that starts after the end of the first second: a flat start over [0, 1] s.
const std::vector<std::string> kFlat = {"fault.f1.start_s=1.45", "fault.f1.duration_s=0.01"};

TEST(MultiMachine, Case4SteadyStateIsThePowerFlow) {
  const Scenario s = paper("case4");
  const ConverterPowerFlow pf = power_flow_with_converters(s);
  ASSERT_TRUE(pf.result.converged);
  const SimulationResult r = simulate_rms(s, {});
  // Generator 1 (slack) and 3 (PV): the machines deliver the flow's P and Q at its voltage.
  for (const auto& [name, gen, bus] : {std::tuple{"g1", 0, 0}, std::tuple{"g3", 2, 2}}) {
    EXPECT_NEAR(first(r, std::string(name) + ".p_mw"), pf.result.gen_p_mw[gen], 1e-6) << name;
    EXPECT_NEAR(first(r, std::string(name) + ".q_mvar"), pf.result.gen_q_mvar[gen], 1e-6) << name;
    EXPECT_NEAR(first(r, std::string(name) + ".u_pu"), pf.result.vm_pu[bus], 1e-9) << name;
  }
  EXPECT_NEAR(first(r, "gfl.u_pu"), pf.result.vm_pu[1], 1e-9);
  // The converter injects I_cd,ref at that voltage (unity power factor).
  EXPECT_NEAR(first(r, "gfl.p_mw"), 0.817 * 200.0 * pf.result.vm_pu[1], 1e-6);
  // Half of each load's P is a motor: bus 5 (90 MW), 7 (100 MW), 9 (125 MW).
  EXPECT_NEAR(first(r, "m5.p_mw"), 45.0, 1e-6);
  EXPECT_NEAR(first(r, "m9.p_mw"), 62.5, 1e-6);
}

TEST(MultiMachine, Case4FlatStartStaysFlatInBothEngines) {
  // Issue #11 item 3: ≤ 1e-4 pu over 1 s in RMS, ≤ 1e-3 pu in EMT.
  const Scenario s = paper("case4", kFlat);
  const SimulationResult rms = simulate_rms(s, {}), emt = simulate_emt(s, {});
  EXPECT_LE(drift(rms, ".u_pu", 1.0), 1e-4);
  EXPECT_LE(drift(emt, ".u_pu", 1.0), 1e-3);
  EXPECT_LE(drift(rms, ".speed_pu", 1.0), 1e-6);
  EXPECT_LE(drift(emt, ".speed_pu", 1.0), 1e-4);
}

TEST(MultiMachine, Case5FlatStartWithoutMotorsIsFlatToMicroUnits) {
  const Scenario s = paper("case5", kFlat);
  EXPECT_LE(drift(simulate_rms(s, {}), ".u_pu", 1.0), 1e-6);
  EXPECT_LE(drift(simulate_emt(s, {}), ".u_pu", 1.0), 1e-4);
  // A negative line charging (an inductor to ground in EMT) starts flat too.
  std::vector<std::string> sets = kFlat;
  sets.push_back("network.branch.9-4.b_pu=-0.3");
  EXPECT_LE(drift(simulate_emt(paper("case5", sets), {}), ".u_pu", 1.0), 1e-4);
}

TEST(MultiMachine, EmtRefusesANegativeResistanceLoad) {
  // case300's loads with negative P become negative resistances at their solved voltage.
  try {
    simulate_emt(
        load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case300_dynamic.toml"), {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("negative resistance"), std::string::npos) << e.what();
  }
}

// Scale: MATPOWER case118 (54 machines) and case300 (69 machines, taps and phase shifters) with
// [network.default_machine], and case39 with two converters and the New England machine data:
// flat starts in RMS; case118 in EMT
// against RMS through a fault (rotor angles within 1.5°, voltages within 0.01 pu after the
// first cycles: measured 0.75° and 0.0018 pu).
Scenario example(const std::string& name, const std::vector<std::string>& sets = {}) {
  return load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/" + name + ".toml", sets);
}

TEST(MultiMachine, LargeCasesStartFlatAndKeepSynchronism) {
  for (const char* c : {"case118_dynamic", "case300_dynamic", "case39_converters"}) {
    const SimulationResult flat = simulate_rms(
        example(c, {"fault.f1.start_s=2.9", "fault.f1.duration_s=0.01", "simulation.t_end_s=3"}),
        {});
    EXPECT_LE(drift(flat, ".u_pu", 2.0), 1e-6) << c;
    EXPECT_LE(drift(flat, ".delta_deg", 2.0), 1e-5) << c;
    const SimulationResult r = simulate_rms(example(c, {"simulation.t_end_s=3"}), {});
    EXPECT_EQ(r.summary["machines_synchronism"], "kept") << c;
    EXPECT_EQ(r.summary["synchronism"], "kept") << c;
  }
}

TEST(MultiMachine, Case118EnginesAgree) {
  const Scenario s = example("case118_dynamic", {"simulation.t_end_s=0.6"});
  const SimulationResult rms = simulate_rms(s, {}), emt = simulate_emt(s, {});
  ASSERT_EQ(rms.series.rows.size(), emt.series.rows.size());
  const auto t = rms.series.column("t_s");
  double dd = 0.0, du = 0.0;
  for (const auto& c : rms.series.columns) {
    const bool angle = c.size() > 10 && c.compare(c.size() - 10, 10, ".delta_deg") == 0;
    const bool volt = c.size() > 5 && c.compare(c.size() - 5, 5, ".u_pu") == 0;
    if (!angle && !volt) continue;
    const auto a = rms.series.column(c), b = emt.series.column(c);
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (angle) dd = std::max(dd, std::fabs(a[i] - b[i]));
      // After the first cycles of the fault's application and clearing (the EMT meters).
      if (volt && std::fabs(t[i] - 0.1) > 0.05 && std::fabs(t[i] - 0.2) > 0.05)
        du = std::max(du, std::fabs(a[i] - b[i]));
    }
  }
  EXPECT_LE(dd, 1.5);
  EXPECT_LE(du, 0.01);
}

// case39 with the New England machine data (Athay et al., two-axis, DC1A exciters of our
// choice; the scenario's comments): both engines keep synchronism through the bus-16 fault,
// and each machine's largest swing about the centre of inertia agrees within 3° (measured:
// 2.3° at most, 12.7–36.5° RMS against 13.5–38.5° EMT; the EMT machines carry stator
// transients).
TEST(MultiMachine, Case39EnginesAgreeOnTheSwings) {
  const Scenario s = example("case39_converters", {"simulation.t_end_s=3"});
  const SimulationResult rms = simulate_rms(s, {}), emt = simulate_emt(s, {});
  for (const auto* r : {&rms, &emt}) {
    EXPECT_EQ(r->summary["machines_synchronism"], "kept");
    EXPECT_EQ(r->summary["synchronism"], "kept");
  }
  int n = 0;
  for (const auto& [name, m] : rms.summary["machines"].items()) {
    const double a = m["max_angle_swing_deg"].get<double>();
    const double b = emt.summary["machines"][name]["max_angle_swing_deg"].get<double>();
    EXPECT_GT(a, 10.0) << name;
    EXPECT_NEAR(a, b, 3.0) << name;
    ++n;
  }
  EXPECT_EQ(n, 8);
}

// The paper's Case 4 (remote: δ_c rises on fault, the traditional law's lowest U_c after the
// overvoltage below the decoupled law's) and Case 5 (nearby: δ_c falls on fault, as in
// Case 1), in both engines, and their agreement: δ_c change within 5°, voltage extremes within
// 0.05 pu (measured: 3.1° and 0.045 pu at most) (the EMT engine's machines carry stator transients
// the phasor model does not).
TEST(MultiMachine, Case4And5DirectionsAndCrossEngineAgreement) {
  for (const char* c : {"case4", "case5"}) {
    for (const char* st : {"traditional", "decoupled"}) {
      const Scenario s = paper(c, {std::string("converter.gfl.lvrt.strategy=") + st});
      const SimulationResult rms = simulate_rms(s, {}), emt = simulate_emt(s, {});
      const std::string what = std::string(c) + " " + st;
      for (const auto* r : {&rms, &emt}) {
        EXPECT_EQ(r->summary["synchronism"], "kept") << what;
        const double dd = metric(*r, "delta_change_on_fault_deg");
        if (std::string(c) == "case4")
          EXPECT_GT(dd, 10.0) << what;
        else
          EXPECT_LT(dd, -5.0) << what;
      }
      EXPECT_NEAR(metric(emt, "delta_change_on_fault_deg"),
                  metric(rms, "delta_change_on_fault_deg"), 5.0)
          << what;
      EXPECT_NEAR(metric(emt, "min_voltage_pu_post"), metric(rms, "min_voltage_pu_post"), 0.05)
          << what;
      EXPECT_NEAR(metric(emt, "max_voltage_pu_post"), metric(rms, "max_voltage_pu_post"), 0.05)
          << what;
    }
  }
  for (const char* engine : {"rms", "emt"}) {
    auto run = [&](const char* st) {
      const Scenario s = paper("case4", {std::string("converter.gfl.lvrt.strategy=") + st});
      return std::string(engine) == "rms" ? simulate_rms(s, {}) : simulate_emt(s, {});
    };
    EXPECT_LT(metric(run("traditional"), "min_voltage_pu_post") + 0.05,
              metric(run("decoupled"), "min_voltage_pu_post"))
        << engine;
  }
}

// Case 5's overvoltage: the peak (the first cycle after clearing, set by the converter's
// delays) is the same under both laws here (docs/VALIDATION.md), but once the decoupled
// compensation is on it holds Q_c near zero, and U_c spends less time above 1.1 pu: about 20
// against 35 ms (RMS), 18 against 32 ms (EMT).
TEST(MultiMachine, Case5DecoupledLawShortensTheOvervoltage) {
  auto time_above = [](const SimulationResult& r, double level) {
    const std::size_t t = r.series.col("t_s"), u = r.series.col("u_pu");
    const double clearing = 0.2;
    double above = 0.0;
    for (std::size_t i = 1; i < r.series.rows.size(); ++i) {
      const auto &a = r.series.rows[i - 1], &b = r.series.rows[i];
      if (b[t] > clearing && a[u] > level) above += b[t] - std::max(a[t], clearing);
    }
    return above;
  };
  for (const char* engine : {"rms", "emt"}) {
    auto run = [&](const char* st) {
      const Scenario s = paper("case5", {std::string("converter.gfl.lvrt.strategy=") + st});
      return std::string(engine) == "rms" ? simulate_rms(s, {}) : simulate_emt(s, {});
    };
    const SimulationResult trad = run("traditional"), dec = run("decoupled");
    const double t_trad = time_above(trad, 1.1), t_dec = time_above(dec, 1.1);
    EXPECT_GT(t_trad, 0.025) << engine;
    EXPECT_LT(t_dec, 0.7 * t_trad) << engine << ": " << t_dec << " s against " << t_trad << " s";
    EXPECT_NEAR(metric(dec, "max_voltage_pu_post"), metric(trad, "max_voltage_pu_post"), 0.03)
        << engine;
  }
}

// Section III on the 9-bus system (machines as E' behind x'_d): Case 4 behaves like Case 2
// (remote, δ_c rising, low-voltage tendency), as the paper says; Case 5's δ_c falls with a
// high-voltage tendency, as Case 1's. Its class reads "remote" here (the paper's "nearby"): on
// the fault U_c stays above U_low − I_max/K_q = 0.1 pu with Z_7 on the converter's base.
TEST(MultiMachine, SectionThreeOnTheNineBusSystem) {
  AnalyzeOptions o;
  const AnalysisResult a4 = analyze(paper("case4"), o), a5 = analyze(paper("case5"), o);
  const auto& f4 = a4.report["fault"];
  EXPECT_EQ(f4["class"], "remote");
  EXPECT_EQ(f4["delta_trend"], "increase");
  EXPECT_EQ(a4.report["tendency"], "low_voltage");
  // The analysis's clearing angle (RMS run of the ideal converter with the motors) against the
  // full simulation's: the calibrated inner dynamics move it by under a degree.
  EXPECT_NEAR(f4["delta_change_deg"].get<double>(),
              metric(simulate_rms(paper("case4"), {}), "delta_change_on_fault_deg"), 1.0);
  EXPECT_EQ(a5.report["fault"]["delta_trend"], "decrease");
  EXPECT_EQ(a5.report["tendency"], "high_voltage");
  // The pre-fault PLL angle equals the power flow's angle at the converter's bus.
  const ConverterPowerFlow pf = power_flow_with_converters(paper("case5"));
  EXPECT_NEAR(a5.report["pre_fault"]["delta_deg"].get<double>(), pf.result.va_deg[1], 1e-6);
}

// Section IV on the 9-bus system: `domain` sees the machines as fixed sources E' behind x'_d,
// as `analyze` does. Its stable equilibrium is the power flow's angle at the converter's bus
// (Case 5 trips nothing, so the post-fault network is the pre-fault one), U_cq vanishes at its
// equilibria for the ideal converter against `analyze`'s post-fault Thevenin equivalent, and
// the boundary's area is the grid of forward runs'. Case 4's motors are refused.
TEST(MultiMachine, StabilityDomainWithTheMachinesAsSources) {
  const Scenario s5 = paper("case5");
  DomainOptions o;
  o.method = DomainMethod::kBoth;
  o.grid_points = 61;
  const DomainResult d = domain_study(s5, o);
  ASSERT_EQ(d.stable.size(), 1u);
  ASSERT_EQ(d.unstable.size(), 1u);
  const ConverterPowerFlow pf = power_flow_with_converters(s5);
  EXPECT_NEAR(d.stable[0].delta_rad, deg_to_rad(pf.result.va_deg[1]), 1e-7);
  ASSERT_EQ(d.notes.size(), 1u);
  EXPECT_NE(d.notes[0].find("E'"), std::string::npos) << d.notes[0];

  const nlohmann::json th = analyze(s5, {}).report["thevenin"]["post_fault"];
  const GflConverterParams& c = s5.converters.front();
  const IdealConverter ideal{
      {Complex(th["u_pu"][0], th["u_pu"][1]), Complex(th["z_pu"][0], th["z_pu"][1])},
      converter_to_system(c.s_mva, s5.base),
      c.refs,
      c.lvrt};
  // U_cq = U·sin θ_v vanishes at each: aligned (the operating point) or opposed (the saddle).
  auto u_cq_zero = [&](double delta_rad) {
    for (const auto& p : equilibria_at_delta(ideal, delta_rad))
      if (std::fabs(p.u_pu * std::sin(p.theta_v_rad)) < 1e-6) return true;
    return false;
  };
  EXPECT_TRUE(u_cq_zero(d.stable[0].delta_rad));
  EXPECT_TRUE(u_cq_zero(d.unstable[0].delta_rad)) << rad_to_deg(d.unstable[0].delta_rad);
  ASSERT_TRUE(d.area_reverse && d.area_grid);
  EXPECT_NEAR(*d.area_grid, *d.area_reverse, 0.02);

  try {
    domain_study(paper("case4"), o);
    ADD_FAILURE() << "Case 4's motors accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("impedance loads only"), std::string::npos) << e.what();
  }
}

// A classical machine (H = 4 s, x'_d = 0.2) delivering 0.8 pu at 1 pu through X = 0.4 to an
// infinite bus; the tests add the fault and the settings.
constexpr const char* kSmib = R"(
[system]
s_base_mva = 100
u_base_kv = 230
f_hz = 60
[source.inf]
bus = "inf"
u_pu = 1.0
z_pu = [0.0, 0.0]
[branch.l1]
from = "g"
to = "inf"
z_pu = [0.0, 0.4]
[machine.g1]
bus = "g"
model = "classical"
s_mva = 100
h_s = 4.0
xd1_pu = 0.2
p_mw = 80
v_pu = 1.0
)";

// A classical machine behind x'_d on an infinite bus through X: small oscillations at
// ω_n = √(ω0·K_s/(2H)), K_s = E'·V·cos δ0 / (x'_d + X) (machine base), undamped (D = 0).
TEST(MultiMachine, ClassicalMachineSwingsAtTheClosedFormFrequency) {
  const std::string text = std::string(kSmib) + R"(
[fault.f1]
bus = "g"
z_pu = [0.0, 2.0]
start_s = 0.1
duration_s = 0.02
[simulation]
t_end_s = 5.0
rtol = 1e-8
atol = 1e-10
)";
  const Scenario s = parse_scenario(text, "smib.toml");
  const SimulationResult r = simulate_rms(s, {});
  // E' and δ0 from the steady state: V = 1 at the terminal, P = 0.8.
  const double x = 0.4, p = 0.8;
  const double theta = std::asin(p * x / 1.0);  // terminal angle against the infinite bus
  const Complex v = std::polar(1.0, theta), i = std::conj(Complex(p, 0.0) / v) + Complex(0.0, 0.0);
  const Complex vt = v;
  const Complex i_line = (vt - 1.0) / Complex(0.0, x);
  const double q = std::imag(vt * std::conj(i_line));
  const Complex e = vt + Complex(0.0, 0.2) * std::conj(Complex(p, q) / vt);
  (void)i;
  const double ks = std::abs(e) * 1.0 * std::cos(std::arg(e)) / (0.2 + x);
  const double wn = std::sqrt(2.0 * kPi * 60.0 * ks / (2.0 * 4.0));
  // The period from the upward zero crossings of the speed deviation after the disturbance.
  const auto t = r.series.column("t_s"), w = r.series.column("g1.speed_pu");
  std::vector<double> ups;
  for (std::size_t k = 1; k < t.size(); ++k)
    if (t[k] > 0.5 && w[k - 1] < 1.0 && w[k] >= 1.0)
      ups.push_back(t[k - 1] + (1.0 - w[k - 1]) / (w[k] - w[k - 1]) * (t[k] - t[k - 1]));
  ASSERT_GE(ups.size(), 3u);
  const double period = (ups.back() - ups.front()) / static_cast<double>(ups.size() - 1);
  EXPECT_NEAR(2.0 * kPi / period, wn, 0.005 * wn);  // small-signal: within 0.5 %
}

// The equal-area criterion in the engine: a classical machine (H = 4 s, x'_d = 0.2) delivering
// 0.8 pu through X = 0.4 to an infinite bus, a bolted fault at its terminal (P_e = 0), cleared
// with the network unchanged: δ_cr = arccos((π − 2δ0)·sin δ0 − cos δ0),
// t_cr = √(4H·(δ_cr − δ0)/(ω0·P_m)). The CCT by bisection on RMS runs (a pole slip: a swing of
// more than 180°) within 0.5 %.
TEST(MultiMachine, ClassicalMachineCctIsTheEqualAreaCriterion) {
  const std::string text = std::string(kSmib) + R"(
[fault.f1]
bus = "g"
start_s = 0.1
duration_s = 0.1
[simulation]
t_end_s = 3.0
rtol = 1e-8
atol = 1e-10
max_step_s = 0.002
)";
  const Scenario s = parse_scenario(text, "smib_cct.toml");
  const double theta = std::asin(0.8 * 0.4);
  const Complex vt = std::polar(1.0, theta);
  const double q = std::imag(vt * std::conj((vt - 1.0) / Complex(0.0, 0.4)));
  const Complex e = vt + Complex(0.0, 0.2) * std::conj(Complex(0.8, q) / vt);
  const double pmax = std::abs(e) / 0.6, d0 = std::arg(e);
  ASSERT_NEAR(pmax * std::sin(d0), 0.8, 1e-12);
  const double dcr = std::acos((kPi - 2.0 * d0) * std::sin(d0) - std::cos(d0));
  const double tcr = std::sqrt(4.0 * 4.0 * (dcr - d0) / (2.0 * kPi * 60.0 * 0.8));
  CctOptions o;
  o.tol_s = 1e-4;
  o.max_s = 1.0;
  const CctResult r = critical_clearing_time(s, o);
  ASSERT_TRUE(r.cct_s);
  EXPECT_NEAR(*r.cct_s, tcr, 0.005 * tcr) << "closed form " << tcr;  // 0.22672 against 0.22675 s
  // The EMT engine with the fault interrupted at the clearing instant (at current zero a fully
  // offset current with r_a = 0 has no zero for 170 ms): the stator transients the phasor model
  // neglects move it by about 1 % (0.2242 s).
  o.engine = "emt";
  o.tol_s = 5e-4;
  const CctResult emt = critical_clearing_time(
      parse_scenario(text, "smib_cct.toml", {"fault.f1.emt_interruption=instant"}), o);
  ASSERT_TRUE(emt.cct_s);
  EXPECT_NEAR(*emt.cct_s, tcr, 0.02 * tcr) << "closed form " << tcr;
}

// Every model with an exciter and a governor starts with zero derivatives in both engines.
TEST(MultiMachine, EveryModelStartsFlatWithExciterAndGovernor) {
  for (const char* model : {"classical", "two_axis", "subtransient"}) {
    std::string text = R"(
[system]
s_base_mva = 100
u_base_kv = 230
f_hz = 60
[source.inf]
bus = "inf"
u_pu = 1.0
z_pu = [0.0, 0.0]
[branch.l1]
from = "g"
to = "inf"
z_pu = [0.01, 0.3]
[load.ld]
bus = "g"
z_pu = [2.0, 0.5]
[machine.g1]
bus = "g"
s_mva = 200
h_s = 5.0
d_pu = 1.0
ra_pu = 0.003
xd_pu = 1.8
xq_pu = 1.7
xd1_pu = 0.3
xq1_pu = 0.55
xd2_pu = 0.25
xq2_pu = 0.25
xl_pu = 0.15
td01_s = 8.0
tq01_s = 0.4
td02_s = 0.03
tq02_s = 0.05
p_mw = 120
v_pu = 1.02
exciter = { se_a = 0.0039, se_b = 1.555 }
governor = { r_pu = 0.05, t1_s = 0.5, t2_s = 1.0, t3_s = 3.0, v_max_pu = 1.2 }
[fault.f1]
bus = "g"
start_s = 1.2
duration_s = 0.01
[simulation]
t_end_s = 1.3
)";
    // Each model reads only its own data (a key it does not use is refused).
    const std::string m(model);
    std::vector<std::string> unused;
    if (m != "subtransient") unused = {"xd2_pu", "xq2_pu", "xl_pu", "td02_s", "tq02_s"};
    if (m == "classical")
      for (const char* k : {"xd_pu", "xq_pu", "xq1_pu", "td01_s", "tq01_s"}) unused.push_back(k);
    for (const auto& k : unused) {
      const auto at = text.find(k + " = ");
      text.erase(at, text.find('\n', at) - at + 1);
    }
    text.replace(text.find("h_s = 5.0"), 0, "model = \"" + m + "\"\n");
    const Scenario s = parse_scenario(text, m + ".toml");
    const SimulationResult rms = simulate_rms(s, {}), emt = simulate_emt(s, {});
    EXPECT_LE(drift(rms, ".u_pu", 1.0), 1e-9) << model;
    EXPECT_LE(drift(rms, ".delta_deg", 1.0), 1e-7) << model;
    EXPECT_LE(drift(emt, ".u_pu", 1.0), 1e-4) << model;
    EXPECT_LE(drift(emt, ".delta_deg", 1.0), 0.01) << model;
    EXPECT_NEAR(first(rms, "g1.p_mw"), 120.0, 1e-6) << model;
    EXPECT_NEAR(first(rms, "g1.u_pu"), 1.02, 1e-9) << model;
  }
}

}  // namespace
}  // namespace ibrsim
