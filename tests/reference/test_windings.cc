// Issue #26 items 2-4: a transformer's windings (YNd1, Dyn11, ...), a load's connection, in both
// engines against the sequence networks worked by hand (docs/MODEL.md §16, "Transformer windings
// and connections"). The circuit: a Thevenin source E = 1∠0 behind zs (zero sequence zs0) at bus
// hv, a transformer hv -> lv of leakage zt with its connection and neutral grounding zg, a
// grounded-wye load zl at lv, an a-g fault at hv or at lv.
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/complex.h"
#include "core/simulation_result.h"
#include "devices/sync_machine/sync_machine.h"
#include "emt/emt_network.h"
#include "io/scenario.h"
#include "network/emt_circuit.h"
#include "network/network.h"
#include "network/sequence_network.h"
#include "network/three_phase.h"
#include "rms/rms_engine.h"

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);  // a = e^{j2π/3}; V_b = a²·V_a
const Complex kZs{0.01, 0.10}, kZs0{0.02, 0.25}, kZt{0.01, 0.12}, kZload{1.0, 0.3};
const Complex kZg{0.02, 0.05};
constexpr double kStep = 20e-6;           // the EMT runs' step
constexpr double kW0 = 2.0 * kPi * 50.0;  // f = 50 Hz

std::string pu(Complex z) {
  return fmt::format("[{}, {}]", z.real(), z.imag());
}
Complex par(Complex a, Complex b) {
  return a * b / (a + b);
}
Complex deg(double d) {
  return std::polar(1.0, d * kPi / 180.0);
}

// The scenario; `measure`: a converter at each bus that injects nothing and measures u1, u2, u0
// (the RMS engine's channels).
std::string scenario_text(const std::string& connection, Complex zg, const std::string& bus,
                          bool measure) {
  std::string text = fmt::format(
      "[system]\ns_base_mva = 100\nu_base_kv = 230\nf_hz = 50\n"
      "[source.s]\nbus = \"hv\"\nu_pu = 1.0\nz_pu = {}\nz0_pu = {}\n"
      "[branch.t]\nfrom = \"hv\"\nto = \"lv\"\nz_pu = {}\ntransformer = true\n"
      "connection = \"{}\"\nz_ground_pu = {}\n"
      "[load.ld]\nbus = \"lv\"\nz_pu = {}\n"
      "[fault.f1]\nbus = \"{}\"\ntype = \"ag\"\nstart_s = 0.02\nduration_s = 0.1\n"
      "[simulation]\nt_end_s = 0.2\n",
      pu(kZs), pu(kZs0), pu(kZt), connection, pu(zg), pu(kZload), bus);
  if (measure)
    for (const char* b : {"hv", "lv"})
      text += fmt::format(
          "[converter.c_{}]\nbus = \"{}\"\ns_mva = 100\ni_max_pu = 1.0\ni_d_ref_pu = 0.0\n"
          "i_q_ref_pu = 0.0\npll = {{ kp = 20.0, ki = 1000.0 }}\n"
          "lvrt = {{ strategy = \"traditional\", u_low_pu = 0.01, k_q = 1.0 }}\n",
          b, b);
  return text;
}

// The sequence networks by hand. The transformer at nominal ratio is, in the positive sequence,
// an ideal τ:1 with τ = e^{jN·30°} (the lv side lags by N·30°) and zt on its lv side; in the
// negative sequence τ̄; in the zero sequence YNd: hv sees zt + 3zg to ground, lv open; Dyn: lv sees
// zt + 3zg, hv open.
struct Expected {
  Complex i_a;  // the fault's phase-a current
  Complex v1_hv, v2_hv, v0_hv, v1_lv, v2_lv, v0_lv;
};
Expected closed_form(const std::string& connection, Complex zg, const std::string& bus,
                     bool load_grounded = true) {
  const bool ynd = connection.rfind("YNd", 0) == 0;
  const int clock = connection.back() == '1' && connection[connection.size() - 2] == '1' ? 11 : 1;
  const Complex tau = deg(30.0 * clock);
  const Complex e = 1.0;
  Expected x{};
  if (bus == "hv") {
    const Complex eth = e * (kZt + kZload) / (kZs + kZt + kZload);
    const Complex z1 = par(kZs, kZt + kZload);
    const Complex z0 = ynd ? par(kZs0, kZt + 3.0 * zg) : kZs0;
    const Complex i1 = eth / (2.0 * z1 + z0);
    x.i_a = 3.0 * i1;
    x.v1_hv = eth - z1 * i1;
    x.v2_hv = -z1 * i1;
    x.v0_hv = -z0 * i1;
    const Complex d = kZload / (kZt + kZload);  // the lv side's divider
    x.v1_lv = x.v1_hv / tau * d;
    x.v2_lv = x.v2_hv * tau * d;
    x.v0_lv = 0.0;  // neither YNd nor Dyn passes the zero sequence
  } else {
    const Complex eth = e / tau * kZload / (kZs + kZt + kZload);
    const Complex z1 = par(kZs + kZt, kZload);
    // (A wye or delta load is open in the zero sequence.)
    const Complex z0 = ynd ? kZload : load_grounded ? par(kZload, kZt + 3.0 * zg) : kZt + 3.0 * zg;
    const Complex i1 = eth / (2.0 * z1 + z0);
    x.i_a = 3.0 * i1;
    x.v1_lv = eth - z1 * i1;
    x.v2_lv = -z1 * i1;
    x.v0_lv = -z0 * i1;
    // hv: the current drawn through the transformer, (V_hv/τ − V_lv)/zt on the lv side, is
    // (E − V_hv)/zs on the hv side (times τ̄ referred): V_hv = (E·zt + zs·τ·V_lv)/(zs + zt).
    x.v1_hv = (e * kZt + kZs * tau * x.v1_lv) / (kZs + kZt);
    x.v2_hv = kZs * std::conj(tau) * x.v2_lv / (kZs + kZt);
    x.v0_hv = 0.0;
  }
  return x;
}

double at(const SimulationResult& r, const std::string& col, double t) {
  const std::size_t c = r.series.col(col), tc = r.series.col("t_s");
  for (const auto& row : r.series.rows)
    if (std::fabs(row[tc] - t) < 1e-9) return row[c];
  ADD_FAILURE() << "no row at " << t;
  return 0.0;
}

struct Case {
  std::string connection, bus;
  Complex zg;
};
const std::vector<Case> kCases = {
    {"YNd1", "hv", 0.0},  {"YNd1", "lv", 0.0},  {"YNd1", "hv", kZg},
    {"Dyn11", "hv", 0.0}, {"Dyn11", "lv", 0.0}, {"Dyn11", "lv", kZg},
};
std::string label(const Case& c) {
  return fmt::format("{} fault at {} zg {}", c.connection, c.bus, pu(c.zg));
}

// ---- The sequence networks (network/sequence_network.h) ---------------------------------------

// The solved sequence voltages at both buses and the fault's current, by the library's sequence
// networks: the positive sequence with Z_f1 as a shunt, solved from Y·V = E/zs.
Expected solve_by_sequence_networks(const Scenario& s, std::size_t fault_bus) {
  const Network& net = s.network;
  UnbalancedFaultShape shape;
  const FaultSequenceEquivalent eq = fault_sequence_equivalent(net, fault_bus, shape, {});
  EXPECT_TRUE(eq.z_f1.has_value());
  const Eigen::SparseMatrix<Complex> y = admittance_matrix(net, {Shunt{"f1", fault_bus, *eq.z_f1}});
  Eigen::VectorXcd rhs = Eigen::VectorXcd::Zero(static_cast<Eigen::Index>(net.buses.size()));
  for (const Source& src : net.sources)
    rhs(static_cast<Eigen::Index>(src.bus)) += src.u_pu / src.z_pu;
  const Eigen::VectorXcd v = Eigen::MatrixXcd(y).fullPivLu().solve(rhs);
  const FaultSequenceSolution sol =
      solve_fault_sequences(eq, v(static_cast<Eigen::Index>(fault_bus)));
  const std::size_t hv = *net.find_bus("hv"), lv = *net.find_bus("lv");
  Expected x{};
  x.i_a = sol.i_abc[0];
  x.v1_hv = v(static_cast<Eigen::Index>(hv));
  x.v1_lv = v(static_cast<Eigen::Index>(lv));
  x.v2_hv = negative_sequence_voltage(eq, sol, hv);
  x.v2_lv = negative_sequence_voltage(eq, sol, lv);
  x.v0_hv = zero_sequence_voltage(eq, sol, hv);
  x.v0_lv = zero_sequence_voltage(eq, sol, lv);
  return x;
}

TEST(Windings, SequenceNetworksEqualTheClosedForms) {
  for (const Case& c : kCases) {
    const Scenario s = parse_scenario(scenario_text(c.connection, c.zg, c.bus, false), "w.toml");
    const Expected want = closed_form(c.connection, c.zg, c.bus);
    const Expected got = solve_by_sequence_networks(s, *s.network.find_bus(c.bus));
    const std::string what = label(c);
    EXPECT_LT(std::abs(got.i_a - want.i_a), 1e-9 * std::abs(want.i_a)) << what << got.i_a;
    for (auto [g, w, name] :
         {std::tuple{got.v1_hv, want.v1_hv, "V1 hv"}, std::tuple{got.v2_hv, want.v2_hv, "V2 hv"},
          std::tuple{got.v0_hv, want.v0_hv, "V0 hv"}, std::tuple{got.v1_lv, want.v1_lv, "V1 lv"},
          std::tuple{got.v2_lv, want.v2_lv, "V2 lv"}, std::tuple{got.v0_lv, want.v0_lv, "V0 lv"}})
      EXPECT_LT(std::abs(g - w), 1e-9) << what << " " << name << ": " << g << " against " << w;
  }
}

// Across the transformer the positive sequence turns by −N·30° and the negative by +N·30°:
// with the fault at hv, V1_lv/V1_hv and V2_lv/V2_hv differ by the same divider and by 2·N·30°.
TEST(Windings, TheNegativeSequenceTurnsTheOtherWay) {
  for (const auto& [connection, lag] : {std::pair{"YNd1", 30.0}, std::pair{"Dyn11", -30.0}}) {
    const Scenario s = parse_scenario(scenario_text(connection, 0.0, "hv", false), "w.toml");
    const Expected got = solve_by_sequence_networks(s, *s.network.find_bus("hv"));
    const Complex d = kZload / (kZt + kZload);
    const double turn1 = std::arg(got.v1_lv / got.v1_hv / d) * 180.0 / kPi;
    const double turn2 = std::arg(got.v2_lv / got.v2_hv / d) * 180.0 / kPi;
    EXPECT_NEAR(turn1, -lag, 1e-9) << connection;
    EXPECT_NEAR(turn2, lag, 1e-9) << connection;
  }
}

// The zero-sequence block of each connection, by hand, at an off-nominal ratio t = 1.05 with
// charging (z0 = z of a transformer): YNyn through with z + 3zg/t² + 3zg, YNd the from side's
// 1/(t²·z + 3zg) (y_ff) to ground, Dyn the to side's 1/(z + 3zg), Yy and Dd nothing but b/2.
TEST(Windings, ZeroSequenceBlockOfEachConnection) {
  Branch br;
  br.z_pu = kZt;
  br.b_pu = 0.02;
  br.tap_ratio = 1.05;
  br.z_ground_pu = kZg;
  const double t = 1.05;
  const Complex yc(0.0, 0.01);
  for (const std::string& name : winding_connection_names()) {
    br.windings = *parse_winding_connection(name);
    const BranchAdmittance y = zero_sequence_admittance(br);
    BranchAdmittance want{yc / (t * t), 0.0, 0.0, yc};
    if (name == "YNyn0") {
      const Complex ys = 1.0 / (kZt + 3.0 * kZg / (t * t) + 3.0 * kZg);
      want = {(ys + yc) / (t * t), -ys / t, -ys / t, ys + yc};
    } else if (name.rfind("YNd", 0) == 0) {
      want.ff += 1.0 / (t * t * kZt + 3.0 * kZg);
    } else if (name.rfind("Dyn", 0) == 0) {
      want.tt += 1.0 / (kZt + 3.0 * kZg);
    }
    EXPECT_LT(std::abs(y.ff - want.ff), 1e-12) << name;
    EXPECT_LT(std::abs(y.ft - want.ft), 1e-12) << name;
    EXPECT_LT(std::abs(y.tf - want.tf), 1e-12) << name;
    EXPECT_LT(std::abs(y.tt - want.tt), 1e-12) << name;
    EXPECT_EQ(winding_connection_name(br.windings), name);
  }
  // The positive sequence: the clock's 30° per hour as a from-end shift.
  br.windings = *parse_winding_connection("YNd11");
  const BranchAdmittance y1 = branch_admittance(br);
  const Complex tau = t * deg(330.0), ys = 1.0 / kZt;
  EXPECT_LT(std::abs(y1.ft + ys / std::conj(tau)), 1e-12);
  EXPECT_LT(std::abs(y1.tf + ys / tau), 1e-12);
}

// A load's connection in the sequence networks: a wye's and a delta's zero sequence is open, the
// negative sequence the same as a grounded wye's.
TEST(Windings, LoadConnectionsInTheSequenceNetworks) {
  for (const std::string c : {"wye_grounded", "wye", "delta"}) {
    const Scenario s = parse_scenario(scenario_text("YNd1", 0.0, "lv", false), "w.toml",
                                      {"load.ld.connection=\"" + c + "\""});
    const std::size_t lv = *s.network.find_bus("lv");
    const SequenceColumn z0 = sequence_column(s.network, Sequence::kZero, lv, {});
    const SequenceColumn z2 = sequence_column(s.network, Sequence::kNegative, lv, {});
    EXPECT_LT(std::abs(z2.driving_point() - par(kZs + kZt, kZload)), 1e-12) << c;
    if (c == "wye_grounded")
      EXPECT_LT(std::abs(z0.driving_point() - kZload), 1e-12);
    else
      EXPECT_TRUE(z0.open) << c;  // nothing grounds lv in the zero sequence
  }
}

// A synchronous machine in the sequence networks (system pu: k = S_machine/S_base = 2): the
// negative sequence k/(r_a + j·x2), x2 by default x′_d (two-axis) or x″_d (subtransient); the
// zero sequence open unless grounded, then k/(r_a + j·x0).
TEST(Windings, MachineSequenceAdmittances) {
  MachineUnitParams u;
  u.s_mva = 200.0;
  u.machine.ra_pu = 0.003;
  u.machine.xd1_pu = 0.3;
  u.machine.xd2_pu = 0.2;
  const SystemBase base{100.0, 230.0, 50.0};
  const Complex ra_x1(0.003, 0.3), ra_x2(0.003, 0.2);
  EXPECT_LT(std::abs(SyncMachine(u, base).rms_negative_sequence_admittance() - 2.0 / ra_x1), 1e-12);
  EXPECT_EQ(SyncMachine(u, base).rms_zero_sequence_admittance(), Complex(0.0));
  u.machine.model = MachineModel::kSubtransient;
  EXPECT_LT(std::abs(SyncMachine(u, base).rms_negative_sequence_admittance() - 2.0 / ra_x2), 1e-12);
  u.machine.x2_pu = 0.25;
  u.machine.x0_pu = 0.08;
  EXPECT_LT(std::abs(SyncMachine(u, base).rms_negative_sequence_admittance() -
                     2.0 / Complex(0.003, 0.25)),
            1e-12);
  EXPECT_EQ(SyncMachine(u, base).rms_zero_sequence_admittance(), Complex(0.0));
  u.machine.grounded = true;
  EXPECT_LT(
      std::abs(SyncMachine(u, base).rms_zero_sequence_admittance() - 2.0 / Complex(0.003, 0.08)),
      1e-12);
}

// ---- The RMS engine ----------------------------------------------------------------------------

TEST(Windings, RmsEngineFaultCurrentAndSequenceVoltages) {
  for (const Case& c : kCases) {
    const Scenario s = parse_scenario(scenario_text(c.connection, c.zg, c.bus, true), "w.toml");
    const SimulationResult r = simulate_rms(s);
    const Expected x = closed_form(c.connection, c.zg, c.bus);
    const std::string what = label(c);
    auto rel = [&](const std::string& col, double want) {
      EXPECT_NEAR(at(r, col, 0.1), want, 1e-3 * std::max(want, 1e-3)) << what << " " << col;
    };
    rel("f1.i_a_pu", std::abs(x.i_a));
    rel("c_hv.u1_pu", std::abs(x.v1_hv));
    rel("c_hv.u2_pu", std::abs(x.v2_hv));
    rel("c_lv.u1_pu", std::abs(x.v1_lv));
    rel("c_lv.u2_pu", std::abs(x.v2_lv));
    rel("c_hv.u0_pu", std::abs(x.v0_hv));
    // The delta side carries no zero sequence: V0 there is 0 when the fault is on the other
    // side, and so the zero-sequence current through the transformer (V0/z_load at lv).
    const bool other_side = (c.connection == "YNd1") == (c.bus == "hv");
    if (other_side)
      EXPECT_LT(at(r, c.bus == "hv" ? "c_lv.u0_pu" : "c_hv.u0_pu", 0.1), 1e-9) << what;
    else
      rel("c_lv.u0_pu", std::abs(x.v0_lv));
  }
}

// ---- The EMT engine's circuit ------------------------------------------------------------------

// The fundamental over the last cycle of samples x(t_n) (the last `n_cycle` of them) as an rms
// phasor in phase a's frame: (2/N)·Σ x_n·e^{−jωt_n}.
Complex fundamental(const std::vector<double>& x, const std::vector<double>& t, std::size_t n_cycle,
                    double w) {
  Complex s = 0.0;
  for (std::size_t k = x.size() - n_cycle; k < x.size(); ++k)
    s += x[k] * std::polar(1.0, -w * t[k]);
  return s * (2.0 / static_cast<double>(n_cycle));
}
// Fortescue (SPEC.md §2b): V1 = (Va + a·Vb + a²·Vc)/3, V2 = (Va + a²·Vb + a·Vc)/3, V0 = mean.
std::array<Complex, 3> sequences(const std::array<Complex, 3>& v) {
  const Complex a2 = kA * kA;
  return {(v[0] + v[1] + v[2]) / 3.0, (v[0] + kA * v[1] + a2 * v[2]) / 3.0,
          (v[0] + a2 * v[1] + kA * v[2]) / 3.0};
}

// Runs the EMT circuit of the scenario with its fault applied from t = 0 for 1 s (the slowest
// DC offset, the source's zero-sequence L/R = 40 ms, decays to e^{−25}), 20 µs steps, and returns
// the fundamentals of the last cycle: the fault's phase-a current and the sequence voltages at hv
// and lv.
struct EmtResult {
  Complex i_a;
  std::array<Complex, 3> hv, lv;  // V0, V1, V2
};
EmtResult run_emt(const Scenario& s) {
  const Network& net = s.network;
  const double w0 = s.base.omega0_rad_s(), h = kStep;
  // The pre-fault phasors.
  Eigen::VectorXcd rhs = Eigen::VectorXcd::Zero(static_cast<Eigen::Index>(net.buses.size()));
  for (const Source& src : net.sources)
    rhs(static_cast<Eigen::Index>(src.bus)) += src.u_pu / src.z_pu;
  const Eigen::VectorXcd v0 = Eigen::MatrixXcd(admittance_matrix(net)).fullPivLu().solve(rhs);
  EmtCircuit circuit(network_nodes(s));
  EmtNetwork en = build_network(s, v0, w0, circuit);
  circuit.initialize(0.0, en.v_init);
  for (int sw : en.fault_switch.at(0)) circuit.set_switch(sw, true);
  const std::size_t hv = *net.find_bus("hv"), lv = *net.find_bus("lv");
  const auto steps = static_cast<std::size_t>(std::lround(1.0 / h));
  const auto cycle = static_cast<std::size_t>(std::lround(2.0 * kPi / w0 / h));
  std::vector<double> t, ia;
  std::array<std::vector<double>, 6> v;
  for (std::size_t n = 1; n <= steps; ++n) {
    const double tn = static_cast<double>(n) * h;
    for (const auto& g : en.grid_sources) {
      std::array<double, 3> e{};
      for (int k = 0; k < 3; ++k) e[k] = phase_value(g.u, w0 * tn, k);
      if (g.coupled >= 0)
        circuit.set_coupled_source_voltages(g.coupled, e);
      else
        for (int k = 0; k < 3; ++k) circuit.set_source_voltage(g.el[k], e[k]);
    }
    circuit.step_to(tn, h);
    if (n + cycle <= steps) continue;
    t.push_back(tn);
    ia.push_back(circuit.current(en.phase_switch[0][0]) * en.phase_sign[0][0]);
    for (int k = 0; k < 3; ++k) {
      v[k].push_back(circuit.voltage(bus_node(hv, k)));
      v[3 + k].push_back(circuit.voltage(bus_node(lv, k)));
    }
  }
  EmtResult r;
  r.i_a = fundamental(ia, t, cycle, w0);
  std::array<Complex, 3> vh{}, vl{};
  for (int k = 0; k < 3; ++k) {
    vh[k] = fundamental(v[k], t, cycle, w0);
    vl[k] = fundamental(v[3 + k], t, cycle, w0);
  }
  r.hv = sequences(vh);
  r.lv = sequences(vl);
  return r;
}

TEST(Windings, EmtFaultCurrentAndSequenceVoltagesEqualTheClosedForms) {
  for (const Case& c : kCases) {
    const Scenario s = parse_scenario(scenario_text(c.connection, c.zg, c.bus, false), "w.toml");
    const Expected x = closed_form(c.connection, c.zg, c.bus);
    const EmtResult r = run_emt(s);
    const std::string what = label(c);
    // 1 % of the fault current as a phasor (magnitude and angle).
    EXPECT_LT(std::abs(r.i_a - x.i_a), 1e-2 * std::abs(x.i_a))
        << what << ": EMT " << r.i_a << " closed form " << x.i_a;
    for (auto [g, w, name] :
         {std::tuple{r.hv[1], x.v1_hv, "V1 hv"}, std::tuple{r.hv[2], x.v2_hv, "V2 hv"},
          std::tuple{r.lv[1], x.v1_lv, "V1 lv"}, std::tuple{r.lv[2], x.v2_lv, "V2 lv"},
          std::tuple{r.hv[0], x.v0_hv, "V0 hv"}})
      EXPECT_LT(std::abs(g - w), 1e-2) << what << " " << name << ": EMT " << g << " against " << w;
    EXPECT_LT(std::abs(r.lv[0] - x.v0_lv), 1e-2) << what << " V0 lv";
    // The zero-sequence current the transformer delivers into its delta side's bus, by that
    // bus's currents: the fault's I0 = I_a/3 if it is there, plus what the bus's other elements
    // draw: lv the load V0/z_load, hv the source V0/z_s0, and the delta side's 1e6 pu to ground.
    // The R-L's companion at step h has the impedance R + jX·tan(ωh/2)/(ωh/2) at ω (the
    // trapezoidal rule's frequency warping, 3e-6 of X at 20 µs: above the 1e-6 checked).
    // Below 1e-6 pu.
    const bool delta_lv = c.connection == "YNd1";
    const std::array<Complex, 3>& vd = delta_lv ? r.lv : r.hv;
    const Complex i_fault0 = (c.bus == "lv") == delta_lv ? r.i_a / 3.0 : Complex(0.0);
    const double wh2 = kW0 * kStep / 2.0;
    const Complex z_other = delta_lv ? kZload : kZs0;
    const Complex z_companion(z_other.real(), z_other.imag() * std::tan(wh2) / wh2);
    const Complex i_t0 = i_fault0 + vd[0] / z_companion + vd[0] / 1e6;
    EXPECT_LT(std::abs(i_t0), 1e-6) << what << ": " << i_t0;
  }
}

// The turns across the transformer in EMT: +30° for the positive sequence and −30° for the
// negative (YNd1, fault at hv), as the closed form's.
TEST(Windings, EmtNegativeSequenceTurnsTheOtherWay) {
  const Scenario s = parse_scenario(scenario_text("YNd1", 0.0, "hv", false), "w.toml");
  const EmtResult r = run_emt(s);
  const Complex d = kZload / (kZt + kZload);
  EXPECT_NEAR(std::arg(r.hv[1] / (r.lv[1] / d)) * 180.0 / kPi, 30.0, 0.1);
  EXPECT_NEAR(std::arg(r.hv[2] / (r.lv[2] / d)) * 180.0 / kPi, -30.0, 0.1);
}

// A wye (floating star) or delta load in both engines: open in the zero sequence, the same in
// the others. A Dyn11 with z_g and the fault at its lv side: Z0 there is zt + 3z_g alone.
TEST(Windings, WyeAndDeltaLoadsInBothEngines) {
  for (const std::string c : {"wye", "delta"}) {
    const Scenario s = parse_scenario(scenario_text("Dyn11", kZg, "lv", false), "w.toml",
                                      {"load.ld.connection=\"" + c + "\""});
    const Expected x = closed_form("Dyn11", kZg, "lv", false);
    // It differs from the grounded-wye load's by more than 1 %: the test sees the connection.
    EXPECT_GT(std::abs(x.i_a - closed_form("Dyn11", kZg, "lv").i_a), 0.01 * std::abs(x.i_a));
    const Expected rms = solve_by_sequence_networks(s, *s.network.find_bus("lv"));
    EXPECT_LT(std::abs(rms.i_a - x.i_a), 1e-9 * std::abs(x.i_a)) << c;
    EXPECT_LT(std::abs(rms.v1_lv - x.v1_lv), 1e-9) << c;
    EXPECT_LT(std::abs(rms.v0_lv - x.v0_lv), 1e-9) << c;
    const EmtResult r = run_emt(s);
    EXPECT_LT(std::abs(r.i_a - x.i_a), 1e-2 * std::abs(x.i_a))
        << c << ": EMT " << r.i_a << " closed form " << x.i_a;
    EXPECT_LT(std::abs(r.lv[1] - x.v1_lv), 1e-2) << c;
    EXPECT_LT(std::abs(r.lv[2] - x.v2_lv), 1e-2) << c;
    EXPECT_LT(std::abs(r.lv[0] - x.v0_lv), 1e-2) << c;
  }
}

}  // namespace
}  // namespace ibrsim
