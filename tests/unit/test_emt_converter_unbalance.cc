// The converter under unbalance in the EMT engine (issue #26 item 5, docs/MODEL.md §16): the
// negative-sequence law and the phase-current limit, balanced currents with law "none", the
// DDSRF-PLL, the DC link's 2ω ripple, the sequence channels. Case 1's circuit with a sustained
// line-to-ground fault at the load bus (cases/examples/case1_slg.toml), averaged model.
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

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);
constexpr double kF = 60.0, kK = 120.0 / 100.0;  // f0; S_c/S_b
constexpr double kEnd = 0.4;                     // the fault from 0.1 s, still applied at the end

Scenario example(std::vector<std::string> sets) {
  sets.insert(sets.begin(), {"fault.f1.duration_s=10", "simulation.t_end_s=0.4",
                             "simulation.output_step_s=1e-4"});
  return load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case1_slg.toml", sets);
}

SimulationResult run(const std::vector<std::string>& sets) {
  EmtOptions o;
  o.waveforms = true;
  return simulate_emt(example(sets), o);
}

Complex positive(const std::array<Complex, 3>& x) {
  return (x[0] + kA * x[1] + kA * kA * x[2]) / 3.0;
}
Complex negative(const std::array<Complex, 3>& x) {
  return (x[0] + kA * kA * x[1] + kA * x[2]) / 3.0;
}

// The fundamental phasors (rms pu, phase a reference) of the PCC voltages and the converter's
// currents (converter base) over the cycle ending at t, by DFT of the waveforms.
struct Phasors {
  std::array<Complex, 3> v, i;
};
Phasors last_cycle(const TimeSeries& w, double t) {
  const std::size_t tc = w.col("t_s");
  const double w0 = 2.0 * kPi * kF, t0 = t - 1.0 / kF;
  Phasors p{};
  double span = 0.0;
  for (std::size_t r = 1; r < w.rows.size(); ++r) {
    const double tr = w.rows[r][tc];
    if (tr <= t0 + 1e-12 || tr > t + 1e-12) continue;
    const double h = tr - w.rows[r - 1][tc];
    span += h;
    const Complex e = std::polar(1.0, -w0 * tr) * h;
    for (std::size_t k = 0; k < 3; ++k) {
      p.v[k] += w.rows[r][1 + k] * e;
      p.i[k] += w.rows[r][4 + k] * e / kK;
    }
  }
  for (std::size_t k = 0; k < 3; ++k) {
    p.v[k] *= 2.0 / span;
    p.i[k] *= 2.0 / span;
  }
  return p;
}

double last(const TimeSeries& ts, const std::string& col) {
  return ts.rows.back()[ts.col(col)];
}

// The amplitude of a channel's component at n·f0 over the last cycle, its mean and drift removed
// (the output grid's window is a cycle only to a sample, and a large mean leaks through the
// difference; a line leaks into a one-cycle DFT): the slope from the means of the last two
// cycles, which a harmonic does not move.
double harmonic(const TimeSeries& ts, const std::string& col, double n) {
  const std::size_t tc = ts.col("t_s"), c = ts.col(col);
  const double period = 1.0 / kF, t_end = ts.rows.back()[tc];
  double sum[2] = {0.0, 0.0}, span[2] = {0.0, 0.0};
  for (std::size_t r = 1; r < ts.rows.size(); ++r) {
    const double t = ts.rows[r][tc], h = t - ts.rows[r - 1][tc];
    if (t <= t_end - 2.0 * period + 1e-12) continue;
    const int k = t > t_end - period + 1e-12 ? 1 : 0;
    sum[k] += ts.rows[r][c] * h;
    span[k] += h;
  }
  const double mean = sum[1] / span[1], slope = (mean - sum[0] / span[0]) / period;
  Complex x = 0.0;
  for (std::size_t r = 1; r < ts.rows.size(); ++r) {
    const double t = ts.rows[r][tc], h = t - ts.rows[r - 1][tc];
    if (t <= t_end - period + 1e-12) continue;
    const double detrended = ts.rows[r][c] - mean - slope * (t - (t_end - 0.5 * period));
    x += detrended * std::polar(1.0, -n * 2.0 * kPi * kF * t) * h;
  }
  return 2.0 * std::abs(x) / span[1];
}

TEST(EmtConverterUnbalance, Vde4120InjectsK2TimesU2Leading90Degrees) {
  const SimulationResult r =
      run({"converter.gfl.lvrt.negative_sequence=vde4120", "converter.gfl.lvrt.k2=0.5"});
  const Phasors p = last_cycle(r.waveforms, kEnd);
  const Complex u2 = negative(p.v), i2 = negative(p.i), i1 = positive(p.i);
  const double lead = rad_to_deg(std::arg(i2 / u2));
  std::printf("vde4120 k2 = 0.5: U2 %.4f I2 %.4f (k2·U2 %.4f) lead %.2f deg, I1 %.4f, U1 %.4f\n",
              std::abs(u2), std::abs(i2), 0.5 * std::abs(u2), lead, std::abs(i1),
              std::abs(positive(p.v)));
  // The limit does not bind: every phase below I_max.
  for (const Complex& x : p.i) EXPECT_LT(std::abs(x), 1.0);
  EXPECT_GT(std::abs(u2), 0.1);  // the fault is unbalanced enough to see the law
  EXPECT_NEAR(std::abs(i2), 0.5 * std::abs(u2), 0.05 * 0.5 * std::abs(u2));
  EXPECT_NEAR(lead, 90.0, 2.0);
  // The channels: the same one-cycle DFT, at the last sample.
  EXPECT_NEAR(last(r.series, "gfl.i2_pu"), std::abs(i2), 1e-3);
  EXPECT_NEAR(last(r.series, "gfl.i1_pu"), std::abs(i1), 1e-3);
  EXPECT_NEAR(last(r.series, "gfl.u2_pu"), std::abs(u2), 1e-3);
  double peak = 0.0;
  for (const Complex& x : p.i) peak = std::max(peak, std::abs(x));
  EXPECT_NEAR(last(r.series, "gfl.i_peak_pu"), peak, 5e-3);
  EXPECT_NEAR(r.summary["converters"]["gfl"]["faults"]["f1"]["max_i2_pu"].get<double>(),
              std::abs(i2), 0.05);
}

TEST(EmtConverterUnbalance, Ieee2800LeadsByItsAngle) {
  const SimulationResult r =
      run({"converter.gfl.lvrt.negative_sequence=ieee2800", "converter.gfl.lvrt.k2=0.5",
           "converter.gfl.lvrt.negative_sequence_angle_deg=98"});
  const Phasors p = last_cycle(r.waveforms, kEnd);
  const double lead = rad_to_deg(std::arg(negative(p.i) / negative(p.v)));
  std::printf("ieee2800 98 deg: lead %.2f deg\n", lead);
  EXPECT_NEAR(lead, 98.0, 2.0);
}

// With a gain that asks for more than the phases can carry, the phase-current limit holds every
// phase at I_max (positive priority: I1 kept, I2 scaled).
TEST(EmtConverterUnbalance, ThePhaseCurrentLimitHoldsEveryPhase) {
  for (const std::string priority : {"positive", "proportional"}) {
    const SimulationResult r =
        run({"converter.gfl.lvrt.negative_sequence=vde4120", "converter.gfl.lvrt.k2=5",
             "converter.gfl.lvrt.current_priority=" + priority});
    const TimeSeries& w = r.waveforms;
    double inst = 0.0;  // instantaneous phase currents after the fault's first cycle
    for (const auto& row : w.rows)
      if (row[0] > 0.1 + 1.0 / kF)
        for (int k = 0; k < 3; ++k) inst = std::max(inst, std::fabs(row[4 + k]) / kK);
    double rms = 0.0;  // the one-cycle rms channel, from the fault's second cycle
    const std::size_t c = r.series.col("gfl.i_peak_pu"), tc = r.series.col("t_s");
    for (const auto& row : r.series.rows)
      if (row[tc] > 0.1 + 2.0 / kF) rms = std::max(rms, row[c]);
    const Phasors p = last_cycle(w, kEnd);
    std::printf(
        "%s priority, k2 = 5: largest phase current %.4f (instantaneous %.4f), I1 %.4f, "
        "I2 %.4f, k2·U2 %.4f\n",
        priority.c_str(), rms, inst, std::abs(positive(p.i)), std::abs(negative(p.i)),
        5.0 * std::abs(negative(p.v)));
    // Positive priority: I1 holds still and the law's I2 alone is scaled, every phase within 2 %
    // of I_max after the fault's first cycle. Proportional: both commands move with the network's
    // response to I2, and the current loop's lag (T_i, T_d) lets the phases overshoot while they
    // settle (measured 2.7 %, at 0.21 s); within 3 %, and at I_max once settled.
    const double tol = priority == "positive" ? 0.02 : 0.03;
    EXPECT_LT(rms, 1.0 + tol) << priority;
    EXPECT_LT(inst, 1.0 + tol) << priority;
    EXPECT_LT(last(r.series, "gfl.i_peak_pu"), 1.005) << priority;
    EXPECT_LT(std::abs(negative(p.i)), 0.95 * 5.0 * std::abs(negative(p.v)));  // limited
  }
}

// Law "none": the negative-sequence loop holds I2 at zero (balanced currents), where today's
// single PI let it flow.
TEST(EmtConverterUnbalance, NoneGivesBalancedCurrents) {
  const SimulationResult r = run({});
  const Phasors p = last_cycle(r.waveforms, kEnd);
  std::printf("none: I2 %.5f I1 %.4f U2 %.4f\n", std::abs(negative(p.i)), std::abs(positive(p.i)),
              std::abs(negative(p.v)));
  EXPECT_LT(std::abs(negative(p.i)), 0.02);
  EXPECT_LT(last(r.series, "gfl.i2_pu"), 0.02);
  // No zero sequence either: the filter is three-wire.
  EXPECT_LT(std::abs(p.i[0] + p.i[1] + p.i[2]) / 3.0, 1e-3);
}

// The DDSRF-PLL: on a sustained a-g fault its ω has no 2ω ripple to speak of (the SRF-PLL's
// U_cq carries the negative sequence at 2·f0); on a balanced fault it follows the SRF-PLL.
TEST(EmtConverterUnbalance, TheDdsrfPllRejectsTheNegativeSequence) {
  const SimulationResult srf = run({});
  const SimulationResult dd = run({"converter.gfl.pll.type=ddsrf"});
  const double r_srf = harmonic(srf.series, "gfl.omega_rad_s", 2.0),
               r_dd = harmonic(dd.series, "gfl.omega_rad_s", 2.0);
  std::printf("omega ripple at 2 f0: srf %.4f rad/s, ddsrf %.5f rad/s\n", r_srf, r_dd);
  EXPECT_GT(r_srf, 1.0);
  EXPECT_LT(r_dd, 0.02 * r_srf);
}

TEST(EmtConverterUnbalance, TheDdsrfPllFollowsTheSrfPllOnABalancedFault) {
  const std::vector<std::string> abc = {"fault.f1.type=abc", "fault.f1.duration_s=0.15",
                                        "fault.f1.z_ohm=[0.0, 26.45]"};
  std::vector<std::string> with = abc;
  with.push_back("converter.gfl.pll.type=ddsrf");
  EmtOptions o;
  const SimulationResult srf = simulate_emt(example(abc), o);
  const SimulationResult dd = simulate_emt(example(with), o);
  const std::size_t c = srf.series.col("gfl.delta_deg");
  double worst = 0.0;
  for (std::size_t r = 0; r < srf.series.rows.size() && r < dd.series.rows.size(); ++r)
    worst = std::max(worst, std::fabs(srf.series.rows[r][c] - dd.series.rows[r][c]));
  const double d_srf = srf.summary["delta_change_on_fault_deg"].get<double>(),
               d_dd = dd.summary["delta_change_on_fault_deg"].get<double>();
  std::printf("balanced fault: delta change srf %.3f ddsrf %.3f deg, largest difference %.3f deg\n",
              d_srf, d_dd, worst);
  EXPECT_NEAR(d_dd, d_srf, 1.5);
  EXPECT_LT(worst, 4.0);
}

// The dual-sequence current loop (positive and negative frames) on a balanced fault, where the
// negative sequence is zero, follows the single dq PI (whose closed loop is the phasor face's lag
// T_i): its frames' resonant sum has the same envelope e^{−t/T_i} (docs/MODEL.md §16). A loop
// whose cross-decoupling runs on the DDSRF's filtered sequences lags it: P and Q 10 % of S_c
// apart 30 ms after the fault (measured before the loop was rebuilt).
TEST(EmtConverterUnbalance, TheDualCurrentLoopFollowsTheSinglePiOnABalancedFault) {
  const std::vector<std::string> abc = {"fault.f1.type=abc", "fault.f1.duration_s=0.15",
                                        "fault.f1.z_ohm=[0.0, 26.45]"};
  std::vector<std::string> dual = abc;
  dual.push_back("converter.gfl.lvrt.negative_sequence=vde4120");  // I2 = K2·U2 = 0
  EmtOptions o;
  const SimulationResult single = simulate_emt(example(abc), o);
  const SimulationResult two = simulate_emt(example(dual), o);
  double worst = 0.0;
  for (const char* ch : {"gfl.p_mw", "gfl.q_mvar"}) {
    const std::size_t c = single.series.col(ch), t = single.series.col("t_s");
    for (std::size_t r = 0; r < single.series.rows.size() && r < two.series.rows.size(); ++r) {
      const double tr = single.series.rows[r][t];
      if (tr < 0.1 + 1.0 / kF || tr > 0.25) continue;  // on fault, after its first cycle
      worst = std::max(worst, std::fabs(single.series.rows[r][c] - two.series.rows[r][c]) / 120.0);
    }
  }
  std::printf("balanced fault: dual loop vs single PI, largest P/Q difference %.4f of S_c\n",
              worst);
  EXPECT_LT(worst, 0.035);
}

// The negative-sequence current's rise on a line-to-line fault (IEEE 2800's law): the averaged
// model's dual loop against the ideal current source, whose I2 is the command through the exact
// lag T_i: the 90 % rise times within 5 ms (the loop with the DDSRF's filtered sequences in its
// cross-decoupling took 48 ms against 28 ms).
TEST(EmtConverterUnbalance, TheNegativeSequenceCurrentRisesAsTheIdealSourceLag) {
  // At the PCC through an impedance, K2 = 0.5: the phase-current limit does not bind (I2 is
  // the law's, not the limit's).
  const std::vector<std::string> bc = {
      "fault.f1.type=bc", "fault.f1.bus=pcc", "fault.f1.z_ohm=[63.85, 104.74]",
      "converter.gfl.lvrt.negative_sequence=ieee2800", "converter.gfl.lvrt.k2=0.5"};
  std::vector<std::string> ideal = bc;
  ideal.push_back("converter.gfl.emt_model=ideal_current_source");
  EmtOptions o;
  auto rise = [](const SimulationResult& r) {
    const std::size_t t = r.series.col("t_s"), c = r.series.col("gfl.i2_pu");
    double final = 0.0;
    int n = 0;
    for (const auto& row : r.series.rows)
      if (row[t] > 0.3) final += row[c], ++n;
    final /= n;
    for (const auto& row : r.series.rows)
      if (row[t] >= 0.1 && row[c] >= 0.9 * final) return row[t] - 0.1;
    return 1.0;
  };
  const double averaged = rise(simulate_emt(example(bc), o)),
               lagged = rise(simulate_emt(example(ideal), o));
  std::printf("bc fault, I2's 90 %% rise: averaged %.1f ms, ideal source %.1f ms\n", 1e3 * averaged,
              1e3 * lagged);
  EXPECT_NEAR(averaged, lagged, 0.005);
}

// A fault's DC offset in the converter's phase currents: the dual loop's resonant part has no
// gain at DC, its proportional part places that pole at −1/(4·T_i) (docs/MODEL.md §16): 100 ms
// after a line-to-line fault no phase's one-cycle mean is above 0.005 pu (with the pole left to
// the filter's L/R = 0.13 s: 0.017 pu).
TEST(EmtConverterUnbalance, AFaultsDcOffsetLeavesTheConverterCurrents) {
  const SimulationResult r =
      run({"fault.f1.type=bc", "fault.f1.bus=pcc", "fault.f1.z_ohm=[63.85, 104.74]"});
  const TimeSeries& w = r.waveforms;
  const std::size_t tc = w.col("t_s");
  auto dc = [&](double t0) {
    std::array<double, 3> sum{};
    double span = 0.0;
    for (std::size_t k = 1; k < w.rows.size(); ++k) {
      const double t = w.rows[k][tc];
      if (t <= t0 || t > t0 + 1.0 / kF) continue;
      const double h = t - w.rows[k - 1][tc];
      span += h;
      for (std::size_t ph = 0; ph < 3; ++ph) sum[ph] += h * w.rows[k][4 + ph] / kK;
    }
    double worst = 0.0;
    for (double s : sum) worst = std::max(worst, std::fabs(s / span));
    return worst;
  };
  std::printf("bc fault: the phase currents' largest DC: %.4f pu at 0.12 s, %.4f pu at 0.2 s\n",
              dc(0.12), dc(0.2));
  EXPECT_LT(dc(0.2), 0.005);
  // Before the fault none, but for the rectangle rule over a cycle to a step (h·f0 ≈ 1e-3 of
  // the amplitude).
  EXPECT_LT(dc(0.05), 1e-3);
}

// The DC link sees the terminal's instantaneous power: on an a-g fault with negative-sequence
// current its 2ω ripple, |E1·I2 + E2·I1| (E = U + Z_f·I, each sequence; converter pu), moves
// u_dc by |P_2ω| / (2·H_dc·u_dc·2ω0) at 2·f0.
TEST(EmtConverterUnbalance, TheDcLinkCarriesTheTwiceFundamentalRipple) {
  const std::vector<std::string> dc = {"converter.gfl.lvrt.negative_sequence=vde4120",
                                       "converter.gfl.lvrt.k2=0.5",
                                       "converter.gfl.dc_link.u_dc_kv=640",
                                       "converter.gfl.dc_link.c_uf=100",
                                       "converter.gfl.dc_link.kp=2",
                                       "converter.gfl.dc_link.ki=20"};
  const SimulationResult r = run(dc);
  const Phasors p = last_cycle(r.waveforms, kEnd);
  const Complex zf{0.003, 0.15};  // the default filter_z_pu
  const Complex i1 = positive(p.i), i2 = negative(p.i);
  const Complex e1 = positive(p.v) + zf * i1, e2 = negative(p.v) + zf * i2;
  const double p2 = std::abs(e1 * i2 + e2 * i1);
  const double h_dc = 0.5 * 100e-6 * 640e3 * 640e3 / 120e6;  // s, on S_c
  const double u_dc = last(r.series, "gfl.u_dc_pu");
  const double want = p2 / (2.0 * h_dc * u_dc * 2.0 * 2.0 * kPi * kF);
  const double got = harmonic(r.series, "gfl.u_dc_pu", 2.0);
  std::printf("u_dc ripple at 2 f0: %.3e pu (closed form %.3e; P_2w %.4f pu)\n", got, want, p2);
  EXPECT_NEAR(got, want, 0.05 * want);
  // Without the unbalance (a three-phase fault) there is no such ripple.
  std::vector<std::string> bal = dc;
  bal.push_back("fault.f1.type=abc");
  bal.push_back("fault.f1.z_ohm=[0.0, 26.45]");
  const SimulationResult b = run(bal);
  EXPECT_LT(harmonic(b.series, "gfl.u_dc_pu", 2.0), 0.05 * got);
}

// The sequence channels of a motor (system base) and of a converter (its own base): before the
// fault, in a balanced steady state, |I1| is |P + jQ| / (S_b·U1) (the motor's drawn power; the
// converter's i_pu), |I2| nothing, the largest phase current |I1|. Case 3 with an a-g fault.
TEST(EmtConverterUnbalance, TheSequenceChannelsOfAMotorAndAConverter) {
  const Scenario s = load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/case3.toml",
                                   {"fault.f1.type=ag", "simulation.t_end_s=0.2"});
  const SimulationResult r = simulate_emt(s, EmtOptions{});
  const TimeSeries& ts = r.series;
  const std::vector<double>* pre = nullptr;
  for (const auto& row : ts.rows)
    if (row[ts.col("t_s")] <= 0.09 + 1e-9) pre = &row;
  ASSERT_NE(pre, nullptr);
  auto at = [&](const std::string& c) { return (*pre)[ts.col(c)]; };
  const double i_motor =
      std::hypot(at("im.p_mw"), at("im.q_mvar")) / s.base.s_base_mva / at("im.u1_pu");
  std::printf(
      "motor before the fault: i1 %.6f (|S|/U %.6f), i2 %.2e; converter i1 %.6f (i_pu "
      "%.6f)\n",
      at("im.i1_pu"), i_motor, at("im.i2_pu"), at("gfl.i1_pu"), at("gfl.i_pu"));
  EXPECT_NEAR(at("im.i1_pu"), i_motor, 1e-4 * i_motor);
  EXPECT_LT(at("im.i2_pu"), 1e-2 * i_motor);
  EXPECT_NEAR(at("im.i_peak_pu"), i_motor, 2e-3 * i_motor);
  EXPECT_NEAR(at("gfl.i1_pu"), at("gfl.i_pu"), 1e-3);
  EXPECT_LT(at("gfl.i2_pu"), 1e-3);
  EXPECT_NEAR(at("gfl.u1_pu"), at("gfl.u_pu"), 1e-3);
  EXPECT_LT(at("gfl.u2_pu"), 1e-3);
}

}  // namespace
}  // namespace ibrsim
