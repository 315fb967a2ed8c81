// Off-nominal taps and phase shifters (network.h Branch, MATPOWER's model): the EMT circuit's
// tapped element against its equivalent seen through the ratio, the RMS steady state of a
// source – tap transformer – load system against its closed form (with and without charging, with
// a phase shift), the EMT engine's flat run against the phasor solution, a fault on the
// secondary side through both engines, and a tapped branch tripped by its breakers.
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "common.h"
#include "core/complex.h"
#include "core/error.h"
#include "emt/emt_engine.h"
#include "io/scenario.h"
#include "network/emt_circuit.h"
#include "network/three_phase.h"
#include "rms/rms_engine.h"

namespace ibrsim {
namespace {

// Source E = 1.02 behind j0.05 at "hv"; the transformer hv -> lv (tap at hv) z = 0.005 + j0.12
// with total charging b; the load 1.2 + j0.3 at "lv"; a 20 MVA converter injecting 0.5 pu
// (0.1 pu on the 100 MVA base) in phase with its voltage.
struct TwoBus {
  double tap = 1.0, shift_deg = 0.0, b = 0.0;
  Complex z_s{0.0, 0.05};
  std::string fault;  // a [fault] table, or none
  std::string extra;  // more tables
};

constexpr Complex kZ{0.005, 0.12}, kZl{1.2, 0.3};
constexpr double kE = 1.02, kCurrent = 0.1;  // system pu

std::string scenario_text(const TwoBus& c) {
  std::string t = fmt::format(R"(
[system]
s_base_mva = 100
u_base_kv = 230
f_hz = 60
[source.grid]
bus = "hv"
u_pu = {}
z_pu = [{}, {}]
[branch.tx]
from = "hv"
to = "lv"
z_pu = [{}, {}]
b_pu = {}
tap_ratio = {}
shift_deg = {}
[load.ld]
bus = "lv"
z_pu = [{}, {}]
[converter.gfl]
bus = "lv"
s_mva = 20
i_max_pu = 1.0
i_d_ref_pu = 0.5
emt_model = "ideal_current_source"
)",
                              kE, c.z_s.real(), c.z_s.imag(), kZ.real(), kZ.imag(), c.b, c.tap,
                              c.shift_deg, kZl.real(), kZl.imag());
  t += c.extra;
  t += c.fault;
  t += "[simulation]\nt_end_s = 0.2\n";
  return t;
}

Scenario two_bus(const TwoBus& c) {
  return parse_scenario(scenario_text(c), "two_bus_tap.toml");
}

// The converter bus voltage by hand: the source seen through the tap τ = t·e^{jθ} is E/τ behind
// z_s/t²; the secondary's b/2, the series z, the load and the lv end's b/2 give the Thevenin
// equivalent (U_th, Z_th) at lv. The converter's current c·e^{jφ} in phase with U = u·e^{jφ}:
// U_th = e^{jφ}(u − Z_th·c), so (u − Re Z_th·c)² + (Im Z_th·c)² = |U_th|².
Complex closed_form_voltage(const TwoBus& c) {
  const Complex tau = std::polar(c.tap, deg_to_rad(c.shift_deg));
  const Complex yc{0.0, c.b / 2.0};
  const Complex zs = c.z_s / (c.tap * c.tap), e = kE / tau;
  const Complex e1 = e / (1.0 + zs * yc), z1 = zs / (1.0 + zs * yc);
  const Complex z2 = z1 + kZ, y2 = 1.0 / kZl + yc;
  const Complex u_th = e1 / (1.0 + z2 * y2), z_th = z2 / (1.0 + z2 * y2);
  const Complex zc = z_th * kCurrent;
  const double u = zc.real() + std::sqrt(std::norm(u_th) - zc.imag() * zc.imag());
  return std::polar(u, std::arg(u_th) - std::arg(u - zc));
}

double at(const SimulationResult& r, const char* col, double t) {
  const std::size_t ct = r.series.col("t_s"), c = r.series.col(col);
  for (const auto& row : r.series.rows)
    if (row[ct] >= t - 1e-12) return row[c];
  return r.series.rows.back()[c];
}
double last(const SimulationResult& r, const char* col) {
  return r.series.rows.back()[r.series.col(col)];
}
// The largest |x − x0| of a column over the run.
double max_dev(const SimulationResult& r, const char* col, double x0) {
  const std::size_t c = r.series.col(col);
  double m = 0.0;
  for (const auto& row : r.series.rows) m = std::max(m, std::fabs(row[c] - x0));
  return m;
}

// A tapped R-L (ratio t at node a) is the plain R-L behind the source seen through the ratio:
// E/t behind Z_s/t². Both circuits, stepped from rest by either rule, agree to round-off.
TEST(TapElement, IsTheRlSeenThroughTheRatioForBothRules) {
  const double t = 1.1, w0 = 2 * kPi * 60;
  const auto e = [w0](double time) { return std::sin(w0 * time); };
  for (Integration rule : {Integration::kTrapezoidal, Integration::kBackwardEuler}) {
    EmtCircuit tapped(2), plain(2);
    tapped.add_source(0, 0.01, 0.05 / w0, e);
    plain.add_source(0, 0.01 / (t * t), 0.05 / w0 / (t * t),
                     [&](double time) { return e(time) / t; });
    const int el_t = tapped.add_series_rl(0, 1, 0.02, 0.3 / w0, t);
    const int el_p = plain.add_series_rl(0, 1, 0.02, 0.3 / w0);
    tapped.add_series_rc(1, -1, 0.5, 1.0 / (0.8 * w0), t);  // a tapped R-C to ground, at node 1
    plain.add_series_rc(1, -1, 0.5, 1.0 / (0.8 * w0), t);
    for (EmtCircuit* c : {&tapped, &plain}) {
      c->add_resistor(1, -1, 1.5);
      c->add_capacitor(1, -1, 0.05 / w0);
      c->initialize(0.0, {0.0, 0.0});
    }
    double worst = 0.0;
    for (int n = 0; n < 4000; ++n) {
      tapped.step(20e-6, rule);
      plain.step(20e-6, rule);
      worst = std::max({worst, std::fabs(tapped.voltage(1) - plain.voltage(1)),
                        std::fabs(tapped.voltage(0) - t * plain.voltage(0)),
                        std::fabs(tapped.current(el_t) - plain.current(el_p))});
      // The ideal transformer is lossless: the element's power is that of the plain one.
      worst = std::max(worst, std::fabs(tapped.power(el_t) - plain.power(el_p)));
    }
    EXPECT_LT(worst, 1e-12) << static_cast<int>(rule);
    EXPECT_GT(std::fabs(plain.voltage(1)), 0.1);
  }
}

TEST(Taps, RmsSteadyStateEqualsTheClosedForm) {
  for (double b : {0.0, 0.4})
    for (double tap : {1.0, 1.08, 0.93}) {
      TwoBus c;
      c.tap = tap;
      c.b = b;
      const Complex u = closed_form_voltage(c);
      const SimulationResult r = simulate_rms(two_bus(c));
      const std::string what = fmt::format("tap {} b {}", tap, b);
      EXPECT_LT(max_dev(r, "u_pu", std::abs(u)), 1e-7) << what;
      EXPECT_LT(max_dev(r, "delta_deg", rad_to_deg(std::arg(u))), 1e-5) << what;
      EXPECT_NEAR(last(r, "p_mw"), 100.0 * kCurrent * std::abs(u), 1e-5) << what;
      if (tap != 1.0) {  // the tap matters: a per cent or more of voltage
        TwoBus one = c;
        one.tap = 1.0;
        EXPECT_GT(std::fabs(std::abs(closed_form_voltage(one)) - std::abs(u)), 0.01) << what;
      }
    }
}

// Power through a phase shifter from an infinite bus (1.02∠0, tap 1.02: the secondary is 1∠−θ,
// MATPOWER's sign, a positive shift delays the secondary): the converter's 0.1 pu, the only load
// at lv, flows back through z, P = −Re(U·conj((V_sec − U)/z)), and by hand U = u·e^{jφ} with
// (u − Re z·c)² + (Im z·c)² = 1 and φ = −θ − arg(u − z·c).
TEST(Taps, PhaseShiftedBranchInRms) {
  for (double shift : {15.0, -30.0}) {
    TwoBus c;
    c.z_s = 0.0;
    c.tap = 1.02;
    c.shift_deg = shift;
    std::string text = scenario_text(c);
    const auto a = text.find("[load.ld]"), e = text.find("[converter.gfl]");
    text.erase(a, e - a);
    const SimulationResult r = simulate_rms(parse_scenario(text, "phase_shifter.toml"));
    const double u = last(r, "u_pu"), delta = deg_to_rad(last(r, "delta_deg"));
    const Complex v_sec = std::polar(1.0, -deg_to_rad(shift)), uu = std::polar(u, delta);
    const double p_from_lv = -std::real(uu * std::conj((v_sec - uu) / kZ));
    EXPECT_NEAR(p_from_lv * 100.0, 100.0 * kCurrent * u, 1e-5) << shift;
    EXPECT_NEAR(last(r, "p_mw"), 100.0 * kCurrent * u, 1e-5) << shift;
    const Complex zc = kZ * kCurrent;
    const double u_cf = zc.real() + std::sqrt(1.0 - zc.imag() * zc.imag());
    const double d_cf = -deg_to_rad(shift) - std::arg(u_cf - zc);
    EXPECT_NEAR(u, u_cf, 1e-7) << shift;
    EXPECT_NEAR(delta, d_cf, 1e-7) << shift;
  }
}

// A three-phase phase shifter (three R-L elements, each seeing row k of T(θ)/t of the primary
// phases) fed by a balanced set e_k behind R_s-L_s is the plain R-L fed by the rotated set
// (T·e/t)_k = Re(E·e^{−jθ}/t·e^{j(ω0·t − k·2π/3)}) behind R_s/t²-L_s/t²: T commutes with the
// phase-wise source impedance and Tᵀ·T = I. Stepped from rest, both agree to round-off, and T
// (written here from its definition, not the engine's) is a rotation.
TEST(TapElement, APhaseShifterIsTheRlFedByTheRotatedSet) {
  const double t = 1.05, theta = deg_to_rad(25.0), w0 = 2 * kPi * 60;
  std::array<std::array<double, 3>, 3> a{};
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j)
      a[k][j] = (1.0 / 3.0 + 2.0 / 3.0 * std::cos((j - k) * kTwoPiThird - theta)) / t;
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j) {
      double ata = 0.0;
      for (int m = 0; m < 3; ++m) ata += a[m][k] * a[m][j];
      EXPECT_NEAR(ata, k == j ? 1.0 / (t * t) : 0.0, 1e-15);
    }
  for (Integration rule : {Integration::kTrapezoidal, Integration::kBackwardEuler}) {
    EmtCircuit shifted(6), plain(6);
    std::array<int, 3> el_s{}, el_p{};
    for (int k = 0; k < 3; ++k) {
      shifted.add_source(k, 0.01, 0.05 / w0,
                         [=](double time) { return phase_value(1.0, w0 * time, k); });
      plain.add_source(k, 0.01 / (t * t), 0.05 / w0 / (t * t), [=](double time) {
        return phase_value(std::polar(1.0 / t, -theta), w0 * time, k);
      });
      el_s[k] = shifted.add_series_rl(k, 3 + k, 0.02, 0.3 / w0);
      el_p[k] = plain.add_series_rl(k, 3 + k, 0.02, 0.3 / w0);
    }
    for (int k = 0; k < 3; ++k) shifted.set_primary(el_s[k], {0, 1, 2}, a[k]);
    for (EmtCircuit* c : {&shifted, &plain})
      for (int k = 0; k < 3; ++k) {
        c->add_series_rl(3 + k, -1, 1.5, 0.4 / w0);
        c->add_capacitor(3 + k, -1, 0.05 / w0);
      }
    shifted.initialize(0.0, std::vector<double>(6, 0.0));
    plain.initialize(0.0, std::vector<double>(6, 0.0));
    double worst = 0.0, largest = 0.0;
    for (int n = 0; n < 4000; ++n) {
      shifted.step(20e-6, rule);
      plain.step(20e-6, rule);
      for (int k = 0; k < 3; ++k) {
        worst = std::max({worst, std::fabs(shifted.voltage(3 + k) - plain.voltage(3 + k)),
                          std::fabs(shifted.current(el_s[k]) - plain.current(el_p[k])),
                          std::fabs(shifted.power(el_s[k]) - plain.power(el_p[k]))});
        largest = std::max(largest, std::fabs(plain.voltage(3 + k)));
      }
    }
    EXPECT_LT(worst, 1e-12) << static_cast<int>(rule);
    EXPECT_GT(largest, 0.1);
  }
}

// A flat run: the EMT engine's bus voltages, sample by sample, are the phasor solution's.
TEST(Taps, EmtFlatRunEqualsThePhasorSolution) {
  for (double b : {0.0, 0.4})
    for (auto [tap, shift] : {std::pair{1.0, 0.0}, std::pair{1.08, 0.0}, std::pair{1.08, 20.0},
                              std::pair{0.95, -35.0}}) {
      TwoBus c;
      c.tap = tap;
      c.shift_deg = shift;
      c.b = b;
      const Complex u = closed_form_voltage(c);
      EmtOptions o;
      o.waveforms = true;
      const SimulationResult r = simulate_emt(two_bus(c), o);
      const double w0 = 2 * kPi * 60;
      // After the first cycle: the engine's start from the phasor solution kicks the first step by
      // a few 1e-3 pu with or without a tap (4e-3 at tap 1, b = 0); the trapezoidal rule's steady
      // state then sits 5e-5 to 7e-5 pu from the phasor one at the 20 µs step, tap or not.
      const double t_from = 1.0 / 60.0;
      double worst = 0.0;
      for (const auto& row : r.waveforms.rows)
        for (int k = 0; k < 3; ++k) {
          const double d =
              row[0] < t_from ? 0.0 : std::fabs(row[1 + k] - phase_value(u, w0 * row[0], k));
          worst = std::max(worst, d);
        }
      const std::string what = fmt::format("tap {} shift {} b {}", tap, shift, b);
      EXPECT_LT(worst, 1e-4) << what;
      EXPECT_LT(max_dev(r, "u_pu", std::abs(u)), 1e-4) << what;
      EXPECT_LT(max_dev(r, "delta_deg", rad_to_deg(std::arg(u))), 0.01) << what;
      std::printf("%s: largest |v_emt - v_phasor| %.3g pu, |U| %.3g pu, delta %.3g deg\n",
                  what.c_str(), worst, max_dev(r, "u_pu", std::abs(u)),
                  max_dev(r, "delta_deg", rad_to_deg(std::arg(u))));
    }
}

// A fault on the secondary side (lv, 0.02 + j0.2 pu, 0.08 s) behind a tap, and behind a tap
// with a phase shift: both engines agree.
TEST(Taps, SecondaryFaultAgreesBetweenRmsAndEmt) {
  for (double shift : {0.0, 20.0}) {
    TwoBus c;
    c.tap = 1.08;
    c.shift_deg = shift;
    c.b = 0.4;
    c.fault = "[fault.f]\nbus = \"lv\"\nz_pu = [0.02, 0.2]\nstart_s = 0.05\nduration_s = 0.08\n";
    std::string text = scenario_text(c);
    text.replace(text.find("t_end_s = 0.2"), 13, "t_end_s = 0.6");
    const Scenario s = parse_scenario(text, "secondary_fault.toml");
    const SimulationResult rms = simulate_rms(s), emt = simulate_emt(s);
    const double u_on_rms = at(rms, "u_pu", 0.12), u_on_emt = at(emt, "u_pu", 0.12);
    const double d_rms = test_support::metric(rms, "delta_change_on_fault_deg");
    const double d_emt = test_support::metric(emt, "delta_change_on_fault_deg");
    std::printf(
        "shift %g: on-fault U RMS %.5f, EMT %.5f; delta change RMS %.4f, EMT %.4f; end "
        "U %.6f %.6f\n",
        shift, u_on_rms, u_on_emt, d_rms, d_emt, last(rms, "u_pu"), last(emt, "u_pu"));
    EXPECT_LT(u_on_rms, 0.9) << shift;  // a real dip
    EXPECT_NEAR(u_on_emt, u_on_rms, 2e-3) << shift;
    EXPECT_NEAR(d_emt, d_rms, 0.2) << shift;
    // The tap matters more than the tolerance: the same fault without it.
    TwoBus one = c;
    one.tap = 1.0;
    const SimulationResult rms_one =
        simulate_rms(parse_scenario(scenario_text(one), "no_tap.toml"));
    EXPECT_GT(std::fabs(at(rms_one, "u_pu", 0.12) - u_on_rms), 0.02) << shift;
    const Complex u0 = closed_form_voltage(c);
    EXPECT_NEAR(last(rms, "u_pu"), std::abs(u0), 1e-4) << shift;
    EXPECT_NEAR(last(emt, "u_pu"), std::abs(u0), 1e-3) << shift;
    EXPECT_NEAR(last(emt, "delta_deg"), rad_to_deg(std::arg(u0)), 0.05) << shift;
  }
}

// Two tapped transformers in parallel (taps 1.05 and 1.02, the second also with a phase shift
// of 3°, or none), the second tripped by its breakers at
// clearing: both engines settle at the steady state of the network without it, and before the
// fault the EMT engine with breakers sits at the pre-fault phasor solution.
TEST(Taps, ATrippedTapBranchOpensInBothEngines) {
  for (double shift2 : {0.0, 3.0}) {
    TwoBus c;
    c.tap = 1.05;
    c.b = 0.2;
    c.extra = fmt::format(
        "[branch.tx2]\nfrom = \"hv\"\nto = \"lv\"\nz_pu = [0.005, 0.12]\nb_pu = 0.2\n"
        "tap_ratio = 1.02\nshift_deg = {}\n",
        shift2);
    c.fault =
        "[fault.f]\nbus = \"lv\"\nz_pu = [0.02, 0.2]\nstart_s = 0.05\nduration_s = 0.05\n"
        "trip_branches = [\"tx2\"]\n";
    std::string text = scenario_text(c);
    text.replace(text.find("t_end_s = 0.2"), 13, "t_end_s = 0.6");
    const Scenario s = parse_scenario(text, "two_tapped.toml");
    TwoBus post = c;
    post.extra.clear();
    post.fault.clear();
    const double u_post = std::abs(closed_form_voltage(post));
    const double u_pre = std::abs(test_support::steady_converter(s).v);
    ASSERT_GT(std::fabs(u_pre - u_post), 1e-3);
    const SimulationResult rms = simulate_rms(s), emt = simulate_emt(s);
    EXPECT_NEAR(at(emt, "u_pu", 0.045), u_pre, 1e-4);
    EXPECT_NEAR(last(rms, "u_pu"), u_post, 1e-4);
    // The breakers' open resistance (1e4 pu) leaks 1e-4 pu.
    EXPECT_NEAR(last(emt, "u_pu"), u_post, 1e-3);
    std::printf("tx2 shift %g: pre U %.6f EMT %.6f; post U %.6f: RMS %.6f EMT %.6f\n", shift2,
                u_pre, at(emt, "u_pu", 0.045), u_post, last(rms, "u_pu"), last(emt, "u_pu"));
  }
}

}  // namespace
}  // namespace ibrsim
