// Issue #26 (unbalanced faults), the RMS engine against the EMT engine on Case 1's circuit with
// an unbalanced fault at the load bus (cases/examples/case1_slg.toml; ag, bc, bcg):
//  - with the converter injecting nothing (no reference current, LVRT below every on-fault
//    voltage), where both engines solve the same passive circuit: the fault's phase currents
//    (EMT: one-cycle rms, FAULT.i_a_pu...) within 1 % and the PCC's U1 and U2 (EMT: the
//    fundamental of the last on-fault cycle of the terminal waveforms) within 3 %;
//  - with the traditional law and the EMT ideal current source (balanced currents, as in the
//    RMS model; its SRF-PLL sees the negative sequence as a 2ω ripple, docs/MODEL.md §16): the
//    fault currents within 5 %, U1 and U2 within 3 %, the on-fault δ_c change within 3°;
//  - with the traditional law and the EMT averaged model, three-wire under unbalance and with
//    its negative-sequence current loop holding I2 at zero (law "none"), as the RMS model's
//    converter: the same as with the ideal current source (measured numbers in docs/MODEL.md
//    §16; before the dual-sequence control its grounded neutral and single PI drew zero- and
//    negative-sequence current: ag 6.94 against 8.59 pu).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/complex.h"
#include "core/simulation_result.h"
#include "emt/emt_engine.h"
#include "io/scenario.h"
#include "rms/rms_engine.h"

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);
constexpr double kOnFault = 0.24;  // the fault is applied from 0.10 s to 0.25 s

enum class Mode { kPassive, kLawIdealSource, kLawAveraged };

Scenario example(const std::string& type, Mode mode) {
  std::vector<std::string> sets = {"fault.f1.type=" + type, "simulation.t_end_s=0.3"};
  if (mode == Mode::kPassive)
    sets.insert(sets.end(), {"converter.gfl.i_d_ref_pu=0.0", "converter.gfl.lvrt.u_low_pu=0.05"});
  if (mode != Mode::kLawAveraged) sets.push_back("converter.gfl.emt_model=ideal_current_source");
  return load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case1_slg.toml", sets);
}

double at(const TimeSeries& ts, const std::string& col, double t) {
  const std::size_t c = ts.col(col), tc = ts.col("t_s");
  double best = 0.0, dist = 1e9;
  for (const auto& row : ts.rows)
    if (std::fabs(row[tc] - t) < dist) {
      dist = std::fabs(row[tc] - t);
      best = row[c];
    }
  return best;
}

// The converter's channel `gfl.CH` at t in the RMS and the EMT run, and their δ_c changes on
// fault (summary).
std::array<double, 2> both_at(const SimulationResult& rms, const SimulationResult& emt,
                              const char* ch, double t) {
  return {at(rms.series, std::string("gfl.") + ch, t), at(emt.series, std::string("gfl.") + ch, t)};
}
std::array<double, 2> delta_changes(const SimulationResult& rms, const SimulationResult& emt) {
  return {rms.summary["delta_change_on_fault_deg"].get<double>(),
          emt.summary["delta_change_on_fault_deg"].get<double>()};
}

// |V1| and |V2| of the terminal waveforms' fundamental over the cycle ending at t.
std::array<double, 2> emt_sequences(const TimeSeries& w, double t, double f_hz) {
  std::array<Complex, 3> v{};
  const std::size_t tc = w.col("t_s");
  const std::array<std::size_t, 3> vc = {w.col("v_a_pu"), w.col("v_b_pu"), w.col("v_c_pu")};
  const double w0 = 2.0 * kPi * f_hz, t0 = t - 1.0 / f_hz;
  std::size_t n = 0;
  for (const auto& row : w.rows) {
    if (row[tc] <= t0 || row[tc] > t) continue;
    ++n;
    for (std::size_t k = 0; k < 3; ++k) v[k] += row[vc[k]] * std::polar(1.0, -w0 * row[tc]);
  }
  for (auto& x : v) x *= 2.0 / static_cast<double>(n);  // the amplitude: the rms-phasor pu
  const Complex a2 = kA * kA;
  return {std::abs(v[0] + kA * v[1] + a2 * v[2]) / 3.0,
          std::abs(v[0] + a2 * v[1] + kA * v[2]) / 3.0};
}

void compare(const std::string& type, Mode mode) {
  const bool passive = mode == Mode::kPassive;
  const Scenario s = example(type, mode);
  const SimulationResult rms = simulate_rms(s);
  EmtOptions o;
  o.waveforms = true;
  // The fault's instantaneous phase currents: their fundamental over the last on-fault cycle
  // (the one-cycle rms of FAULT.i_a_pu also holds the DC offset, which a loop through the
  // lossless source (R = 0) never damps: 14.9 pu against a fundamental of 8.9 for bc).
  const double w0 = 2.0 * kPi * s.base.f_hz, t0 = kOnFault - 1.0 / s.base.f_hz;
  std::array<Complex, 3> fund{};
  int n = 0;
  o.on_step = [&](double t, const std::vector<std::array<double, 3>>& i) {
    if (t <= t0 || t > kOnFault) return;
    ++n;
    for (std::size_t k = 0; k < 3; ++k) fund[k] += i[0][k] * std::polar(1.0, -w0 * t);
  };
  const SimulationResult emt = simulate_emt(s, o);
  const std::string what =
      type + (passive                         ? " (converter passive)"
              : mode == Mode::kLawIdealSource ? " (traditional law, EMT ideal current source)"
                                              : " (traditional law, EMT averaged model)");
  const std::array<const char*, 3> names = {"f1.i_a_pu", "f1.i_b_pu", "f1.i_c_pu"};
  for (std::size_t k = 0; k < 3; ++k) {
    const double r = at(rms.series, names[k], kOnFault);
    const double e = std::abs(fund[k]) * 2.0 / static_cast<double>(n);
    std::printf("%s %s: RMS %.4f EMT %.4f (one-cycle rms %.4f)\n", what.c_str(), names[k], r, e,
                at(emt.series, names[k], kOnFault));
    if (r < 1e-6)
      EXPECT_LT(e, 1e-3) << what << " " << names[k];
    else
      EXPECT_NEAR(e, r, (passive ? 0.01 : 0.05) * r) << what << " " << names[k];
  }
  const auto [u1, u2] = emt_sequences(emt.waveforms, kOnFault, s.base.f_hz);
  const double r1 = at(rms.series, "gfl.u1_pu", kOnFault),
               r2 = at(rms.series, "gfl.u2_pu", kOnFault);
  std::printf("%s U1: RMS %.4f EMT %.4f  U2: RMS %.4f EMT %.4f  delta change: RMS %.2f EMT %.2f\n",
              what.c_str(), r1, u1, r2, u2, rms.summary["delta_change_on_fault_deg"].get<double>(),
              emt.summary["delta_change_on_fault_deg"].get<double>());
  EXPECT_NEAR(u1, r1, 0.03 * r1) << what;
  EXPECT_NEAR(u2, r2, 0.03 * r2) << what;
  if (!passive) {
    EXPECT_NEAR(emt.summary["delta_change_on_fault_deg"].get<double>(),
                rms.summary["delta_change_on_fault_deg"].get<double>(), 3.0)
        << what;
  }
}

TEST(UnbalancedCrossEngine, Case1CircuitWithThePassiveConverter) {
  for (const std::string type : {"ag", "bc", "bcg"}) compare(type, Mode::kPassive);
}

TEST(UnbalancedCrossEngine, Case1CircuitWithTheTraditionalLaw) {
  for (const std::string type : {"ag", "bc", "bcg"}) compare(type, Mode::kLawIdealSource);
}

TEST(UnbalancedCrossEngine, Case1CircuitWithTheTraditionalLawAveraged) {
  for (const std::string type : {"ag", "bc", "bcg"}) compare(type, Mode::kLawAveraged);
}

// Both laws and the three negative-sequence choices (issue #26, "Cross-engine"): the RMS model's
// converter (rms/negative_sequence_rows.h for vde4120 and ieee2800) against the EMT averaged
// model with its dual-sequence control, on the last on-fault sample of a 0.5 s fault: the
// on-fault δ_c change within 3°, the PCC's U1 and U2 within 3 % and the converter's I2 within 5 %
// (with "none" both below 0.02 pu) while the phase-current limit does not bind (k2 = 0.5,
// I_max = 1.5). With Case 1's own k2 = K_q and I_max = 1 the limit binds in every case (ag: |I1|
// 0.83 and I2 0.22 reach I_max on a phase; bc: I1 0.91 leaves I2 0.09 of a demanded 0.75), I2
// is what the limit leaves, and a 0.5 % difference in the largest phase current (EMT 0.9947
// against 1.0000, bc) is a 5 % difference in I2 (10 % for bcg with the decoupled law: 0.0439
// against 0.0491): there the largest phase current agrees within 1 % and I2 within 1 % of
// I_max. The EMT model's I2 settles slowly with the limit binding (ag: lead 93°
// at 0.24 s, 91° at 0.59 s against 90°), hence the long fault (docs/MODEL.md §16).
void compare_laws(const std::string& type, const std::string& strategy, const std::string& neg,
                  bool binding) {
  constexpr double kSettled = 0.59;
  std::vector<std::string> sets = {
      "fault.f1.type=" + type, "fault.f1.duration_s=0.5", "simulation.t_end_s=0.65",
      "converter.gfl.lvrt.strategy=" + strategy, "converter.gfl.lvrt.negative_sequence=" + neg};
  if (neg == "ieee2800") sets.push_back("converter.gfl.lvrt.negative_sequence_angle_deg=95");
  if (!binding && neg != "none")
    sets.insert(sets.end(), {"converter.gfl.lvrt.k2=0.5", "converter.gfl.i_max_pu=1.5"});
  const Scenario s =
      load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case1_slg.toml", sets);
  const SimulationResult rms = simulate_rms(s);
  const SimulationResult emt = simulate_emt(s);
  const std::string what =
      type + " " + strategy + " " + neg + (binding ? " (limit binding)" : " (k2 0.5, I_max 1.5)");
  auto both = [&](const char* ch) { return both_at(rms, emt, ch, kSettled); };
  const auto [d_r, d_e] = delta_changes(rms, emt);
  const auto u1 = both("u1_pu"), u2 = both("u2_pu"), i2 = both("i2_pu"), pk = both("i_peak_pu");
  std::printf(
      "%s: delta change RMS %.2f EMT %.2f; U1 %.4f/%.4f U2 %.4f/%.4f I2 %.4f/%.4f "
      "peak %.4f/%.4f\n",
      what.c_str(), d_r, d_e, u1[0], u1[1], u2[0], u2[1], i2[0], i2[1], pk[0], pk[1]);
  EXPECT_NEAR(d_e, d_r, 3.0) << what;
  EXPECT_NEAR(u1[1], u1[0], 0.03 * u1[0]) << what;
  EXPECT_NEAR(u2[1], u2[0], 0.03 * u2[0]) << what;
  if (neg == "none") {
    EXPECT_LT(i2[0], 0.02) << what;
    EXPECT_LT(i2[1], 0.02) << what;
    return;
  }
  EXPECT_GT(i2[0], 0.04) << what;
  if (binding) {
    EXPECT_NEAR(pk[0], s.converters[0].refs.i_max_pu, 1e-3) << what;
    EXPECT_NEAR(pk[1], pk[0], 0.01 * pk[0]) << what;
    EXPECT_NEAR(i2[1], i2[0], 0.01 * s.converters[0].refs.i_max_pu) << what;
  } else {
    EXPECT_LT(pk[0], 0.99 * s.converters[0].refs.i_max_pu) << what;
    EXPECT_NEAR(i2[1], i2[0], 0.05 * i2[0]) << what;
  }
}

TEST(UnbalancedCrossEngine, Case1CircuitBothLawsAndTheNegativeSequenceChoices) {
  for (const std::string type : {"ag", "bc", "bcg"})
    for (const std::string strategy : {"traditional", "decoupled"})
      for (const std::string neg : {"none", "vde4120", "ieee2800"})
        for (const bool binding : {false, true}) {
          if (neg == "none" && binding) continue;
          compare_laws(type, strategy, neg, binding);
        }
}

// An open conductor (cases/examples/case1_open_a.toml: phase a of one of two parallel
// circuits open): the converter's on-fault δ_c change within 3°, its U1 and U2 on the last
// on-fault cycle within 3 %, the traditional law and EMT's ideal current source.
TEST(UnbalancedCrossEngine, Case1CircuitWithAnOpenConductor) {
  for (const std::string type : {"open_a", "open_bc"}) {
    const Scenario s =
        load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case1_open_a.toml",
                      {"fault.f1.type=" + type, "simulation.t_end_s=0.3",
                       "converter.gfl.emt_model=ideal_current_source"});
    const SimulationResult rms = simulate_rms(s);
    EmtOptions o;
    o.waveforms = true;
    const SimulationResult emt = simulate_emt(s, o);
    const auto [u1, u2] = emt_sequences(emt.waveforms, kOnFault, s.base.f_hz);
    const double r1 = at(rms.series, "gfl.u1_pu", kOnFault),
                 r2 = at(rms.series, "gfl.u2_pu", kOnFault);
    const double d_rms = rms.summary["delta_change_on_fault_deg"].get<double>(),
                 d_emt = emt.summary["delta_change_on_fault_deg"].get<double>();
    std::printf(
        "%s U1: RMS %.4f EMT %.4f  U2: RMS %.4f EMT %.4f  delta change: RMS %.3f EMT %.3f\n",
        type.c_str(), r1, u1, r2, u2, d_rms, d_emt);
    EXPECT_NEAR(u1, r1, 0.03 * r1) << type;
    EXPECT_NEAR(u2, r2, 0.03 * r2) << type;
    EXPECT_GT(r2, 0.005) << type;  // the unbalance is seen
    EXPECT_NEAR(d_emt, d_rms, 3.0) << type;
  }
}

// An open conductor with the converter injecting negative-sequence current (vde4120, ieee2800 at
// 95°; rms/negative_sequence_rows.h, the break's coupling): cases/examples/case1_open_a.toml
// with the pole open for 0.5 s, the RMS model against the EMT averaged model with its
// dual-sequence control, on the last on-fault sample: the on-fault δ_c change within 3°, U1 and
// U2 within 3 %, the converter's I2 within 5 % (K2 = K_q = 1.5 on U2 of a few hundredths: the
// limit does not bind). Both RMS formulations give the same run within 1e-6.
TEST(UnbalancedCrossEngine, Case1CircuitWithAnOpenConductorAndANegativeSequenceSource) {
  constexpr double kSettled = 0.59;
  for (const std::string type : {"open_a", "open_bc"})
    for (const std::string neg : {"vde4120", "ieee2800"}) {
      std::vector<std::string> sets = {"fault.f1.type=" + type, "fault.f1.duration_s=0.5",
                                       "simulation.t_end_s=0.65",
                                       "converter.gfl.lvrt.negative_sequence=" + neg};
      if (neg == "ieee2800") sets.push_back("converter.gfl.lvrt.negative_sequence_angle_deg=95");
      Scenario s =
          load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case1_open_a.toml", sets);
      s.simulation.rms_network = "ports";
      const SimulationResult rms = simulate_rms(s);
      s.simulation.rms_network = "buses";
      const SimulationResult rms_buses = simulate_rms(s);
      EmtOptions o;
      o.waveforms = true;
      const SimulationResult emt = simulate_emt(s, o);
      const std::string what = type + " " + neg;
      auto both = [&](const char* ch) { return both_at(rms, emt, ch, kSettled); };
      const auto [d_r, d_e] = delta_changes(rms, emt);
      // EMT's U1, U2: the fundamental of the terminal waveforms over the cycle ending there (as
      // the open-conductor test above); the channels' own are printed beside them.
      const auto [e1, e2] = emt_sequences(emt.waveforms, kSettled, s.base.f_hz);
      const auto c1 = both("u1_pu"), c2 = both("u2_pu"), i2 = both("i2_pu");
      const std::array<double, 2> u1 = {c1[0], e1}, u2 = {c2[0], e2};
      std::printf(
          "%s: delta change RMS %.3f EMT %.3f; U1 %.4f/%.4f (channel %.4f) U2 %.4f/%.4f "
          "(channel %.4f) I2 %.4f/%.4f\n",
          what.c_str(), d_r, d_e, u1[0], u1[1], c1[1], u2[0], u2[1], c2[1], i2[0], i2[1]);
      EXPECT_NEAR(d_e, d_r, 3.0) << what;
      EXPECT_NEAR(u1[1], u1[0], 0.03 * u1[0]) << what;
      EXPECT_NEAR(u2[1], u2[0], 0.03 * u2[0]) << what;
      EXPECT_GT(i2[0], 0.01) << what;  // the source is at work
      EXPECT_NEAR(i2[1], i2[0], 0.05 * i2[0]) << what;
      // The two formulations, sample by sample.
      ASSERT_EQ(rms.series.rows.size(), rms_buses.series.rows.size()) << what;
      double worst = 0.0;
      for (const char* c : {"gfl.u1_pu", "gfl.u2_pu", "gfl.i2_pu", "gfl.delta_deg"})
        for (std::size_t k = 0; k < rms.series.rows.size(); ++k)
          worst = std::max(worst, std::fabs(rms.series.rows[k][rms.series.col(c)] -
                                            rms_buses.series.rows[k][rms_buses.series.col(c)]));
      std::printf("%s: ports against buses, largest difference %.2e\n", what.c_str(), worst);
      EXPECT_LT(worst, 1e-6) << what;
    }
}

// The 9-bus Case 5 network with a line-to-ground fault at A&F bus 7 (cases/examples/
// case5_slg.toml: two two-axis machines with exciters, ungrounded in both engines, the
// converter's traditional law, balanced currents): the converter's on-fault δ_c change within
// 3°, U1 within 3 % and U2 within 5 % at the last on-fault sample (measured: −9.00/−9.71°,
// 0.8797/0.8803, 0.2568/0.2477: the RMS machines' negative sequence is r_a + j·x′_d, the EMT
// machines' their two-axis model's own response), the fault current within 3 %.
TEST(UnbalancedCrossEngine, NineBusCase5WithALineToGroundFault) {
  const Scenario s =
      load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case5_slg.toml",
                    {"simulation.t_end_s=0.4"});
  const SimulationResult rms = simulate_rms(s);
  const SimulationResult emt = simulate_emt(s);
  constexpr double kLast = 0.19;  // the fault: 0.1 s to 0.2 s
  const double d_r = rms.summary["delta_change_on_fault_deg"].get<double>(),
               d_e = emt.summary["delta_change_on_fault_deg"].get<double>();
  std::printf("case5_slg: delta change RMS %.2f EMT %.2f\n", d_r, d_e);
  EXPECT_NEAR(d_e, d_r, 3.0);
  for (const auto& [ch, tol] :
       {std::pair{"gfl.u1_pu", 0.03}, std::pair{"gfl.u2_pu", 0.05}, std::pair{"f1.i_a_pu", 0.03}}) {
    const double r = at(rms.series, ch, kLast), e = at(emt.series, ch, kLast);
    std::printf("case5_slg %s: RMS %.4f EMT %.4f\n", ch, r, e);
    EXPECT_NEAR(e, r, tol * r) << ch;
  }
}

}  // namespace
}  // namespace ibrsim
