// Issue #26 (unbalanced faults), the EMT part: every fault type's current in the EMT engine
// against the sequence-network solution of SPEC.md §2b, on a Thevenin source with its own z0,
// a line with its z0 and a grounded-wye load; each phase of a fault opening at its own current
// zero; the coupled R-L companion model against the uncoupled one it must equal when z0 = z.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/complex.h"
#include "core/error.h"
#include "core/simulation_result.h"
#include "emt/emt_engine.h"
#include "io/scenario.h"
#include "network/emt_circuit.h"

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);  // a = e^{j2π/3}; V_b = a²·V_a (SPEC §2b)
constexpr double kF = 50.0;                           // 20 ms: 1000 steps of 20 µs a cycle

// The circuit: source E = 1∠0 behind zs (zero sequence zs0), line zl (zl0) to bus f, a
// grounded-wye load zload at f (the same impedance in every sequence), the fault at f.
const Complex kZs{0.01, 0.10}, kZs0{0.02, 0.25}, kZl{0.02, 0.15}, kZl0{0.06, 0.45};
const Complex kZload{1.0, 0.3};

std::string pu(Complex z) {
  return fmt::format("[{}, {}]", z.real(), z.imag());
}

std::string scenario_text(const std::string& type, Complex zf, Complex zg, double duration_s,
                          double t_end_s) {
  return fmt::format(
      "[system]\ns_base_mva = 100\nu_base_kv = 230\nf_hz = 50\n"
      "[source.s]\nbus = \"src\"\nu_pu = 1.0\nz_pu = {}\nz0_pu = {}\n"
      "[branch.l]\nfrom = \"src\"\nto = \"f\"\nz_pu = {}\nz0_pu = {}\n"
      "[load.ld]\nbus = \"f\"\nz_pu = {}\n"
      "[fault.f1]\nbus = \"f\"\ntype = \"{}\"\nz_pu = {}\nz_ground_pu = {}\nstart_s = 0.02\n"
      "duration_s = {}\n"
      "[simulation]\nt_end_s = {}\noutput_step_s = 0.001\n",
      pu(kZs), pu(kZs0), pu(kZl), pu(kZl0), pu(kZload), type, pu(zf), pu(zg), duration_s, t_end_s);
}

struct Sample {
  double t;
  std::array<double, 3> i;
};

std::vector<Sample> run(const std::string& type, Complex zf, Complex zg, double duration_s,
                        double t_end_s, const std::vector<std::string>& overrides = {}) {
  const Scenario s = parse_scenario(scenario_text(type, zf, zg, duration_s, t_end_s),
                                    "unbalanced.toml", overrides);
  std::vector<Sample> samples;
  EmtOptions o;
  o.on_step = [&](double t, const std::vector<std::array<double, 3>>& i) {
    samples.push_back({t, i.at(0)});
  };
  simulate_emt(s, o);
  return samples;
}

// The fundamental of each phase current over the last cycle, as an rms phasor in phase a's
// frame: (2/T)·Σ i(t_n)·e^{−jωt_n}·h, exact for a sinusoid sampled uniformly over one period
// (i = Re(I·√2·e^{jωt}/√2): a 1 pu rms phasor is an amplitude-1 sinusoid here).
std::array<Complex, 3> fundamental(const std::vector<Sample>& s) {
  const double period = 1.0 / kF, w = 2.0 * kPi * kF, t_end = s.back().t;
  std::array<Complex, 3> x{};
  double span = 0.0;
  for (std::size_t n = 1; n < s.size(); ++n) {
    if (s[n].t <= t_end - period + 1e-9) continue;
    const double h = s[n].t - s[n - 1].t;
    span += h;
    for (int k = 0; k < 3; ++k) x[k] += s[n].i[k] * std::polar(1.0, -w * s[n].t) * h;
  }
  EXPECT_NEAR(span, period, 1e-9);
  for (auto& v : x) v *= 2.0 / period;
  return x;
}

// The sequence networks at the fault bus: the source, the line as a pi section (b_k/2 at each
// end: b1 = b, b0 its zero-sequence charging), the load at the fault bus. In admittances:
// the source end Z_s,k ∥ 2/(j·b_k); Z_k = (that + Z_l,k) ∥ 2/(j·b_k) ∥ Z_load; the open-circuit
// voltage by the positive-sequence dividers.
struct Thevenin3 {
  Complex e, z1, z2, z0;
};
Thevenin3 thevenin(double b1 = 0.0, double b0 = 0.0) {
  const Complex y1(0.0, b1 / 2.0), y0(0.0, b0 / 2.0);
  auto seq = [&](Complex zs, Complex zl, Complex y) {
    const Complex z_src = 1.0 / (1.0 / zs + y);
    return 1.0 / (1.0 / (z_src + zl) + y + 1.0 / kZload);
  };
  const Complex z_src1 = 1.0 / (1.0 / kZs + y1), zp = 1.0 / (y1 + 1.0 / kZload);
  const Complex e = 1.0 * z_src1 / kZs * zp / (z_src1 + kZl + zp);
  return {e, seq(kZs, kZl, y1), seq(kZs, kZl, y1), seq(kZs0, kZl0, y0)};
}

// The closed forms (SPEC.md §2b; symmetrical components, amplitude-invariant), for the types
// whose faulted phases are the reference ones; the others are these rotated.
//  - ag: the boundary conditions V_a = (z_f + z_g)·I_a, I_b = I_c = 0 put the three sequence
//    networks in series: I0 = I1 = I2 = E/(Z1 + Z2 + Z0 + 3(z_f + z_g)), I_a = 3·I1.
//  - bc: V_b − V_c = 2·z_f·I_b, I_a = 0, I_b = −I_c: the positive and negative networks in
//    parallel through 2·z_f, I1 = −I2 = E/(Z1 + Z2 + 2z_f), I0 = 0; I_b = (a² − a)·I1 = −j√3·I1.
//  - bcg: each faulted phase through z_f to the point, z_g to ground, I_a = 0:
//    I1 = E/(Z1 + z_f + Zp∥Zq), Zp = Z2 + z_f, Zq = Z0 + z_f + 3z_g, I2 = −I1·Zq/(Zp + Zq),
//    I0 = −I1·Zp/(Zp + Zq); I_b = I0 + a²·I1 + a·I2, I_c = I0 + a·I1 + a²·I2.
//  - abc: a balanced set I_a = E/(Z1 + z_f) (z_g carries no current).
std::array<Complex, 3> closed_form(const std::string& type, Complex zf, Complex zg,
                                   const Thevenin3& th = thevenin()) {
  const Complex a = kA, a2 = kA * kA;
  if (type == "ag") return {3.0 * th.e / (th.z1 + th.z2 + th.z0 + 3.0 * (zf + zg)), 0.0, 0.0};
  if (type == "bc") {
    const Complex i1 = th.e / (th.z1 + th.z2 + 2.0 * zf), ib = (a2 - a) * i1;
    return {0.0, ib, -ib};
  }
  if (type == "bcg") {
    const Complex zp = th.z2 + zf, zq = th.z0 + zf + 3.0 * zg;
    const Complex i1 = th.e / (th.z1 + zf + zp * zq / (zp + zq));
    const Complex i2 = -i1 * zq / (zp + zq), i0 = -i1 * zp / (zp + zq);
    return {0.0, i0 + a2 * i1 + a * i2, i0 + a * i1 + a2 * i2};
  }
  const Complex ia = th.e / (th.z1 + zf);
  return {ia, a2 * ia, a * ia};
}
// A type whose phases are the reference type's moved on by r (a -> b -> c): phase k + r carries
// phase k's current turned by a^{−r} (a² per step), since the source's phase k + r lags by r·120°.
std::array<Complex, 3> rotated(const std::array<Complex, 3>& ref, int r) {
  std::array<Complex, 3> out{};
  for (int k = 0; k < 3; ++k) out[(k + r) % 3] = ref[k] * std::pow(kA * kA, r);
  return out;
}

struct TypeCase {
  std::string type, reference;
  int rotation;
};

class UnbalancedFaultCurrent : public ::testing::TestWithParam<TypeCase> {};

TEST_P(UnbalancedFaultCurrent, EqualsTheSequenceNetworkSolution) {
  const TypeCase& c = GetParam();
  // Bolted, and with impedances in the phases and to ground (none for line to line).
  const bool ll = c.reference == "bc";
  for (const auto& [zf, zg] :
       {std::pair{Complex(0.0, 0.0), Complex(0.0, 0.0)},
        std::pair{Complex(0.01, 0.02), ll ? Complex(0.0) : Complex(0.05, 0.01)}}) {
    const std::array<Complex, 3> expected = rotated(closed_form(c.reference, zf, zg), c.rotation);
    const std::array<Complex, 3> got = fundamental(run(c.type, zf, zg, 10.0, 0.3));
    double peak = 0.0;
    for (const Complex& x : expected) peak = std::max(peak, std::abs(x));
    for (int k = 0; k < 3; ++k) {
      // Within 0.1 % of the largest phase current (a healthy phase's expected current is 0), as
      // complex phasors (magnitude and angle); measured 4e-6 to 1.3e-5 at 20 µs. The issue asks 1
      // %.
      EXPECT_LT(std::abs(got[k] - expected[k]), 1e-3 * peak)
          << c.type << " phase "
          << "abc"[k] << " z_f " << zf << " z_g " << zg << ": EMT " << got[k] << " closed form "
          << expected[k];
      if (std::abs(expected[k]) > 0.1 * peak) {
        EXPECT_LT(std::abs(got[k] - expected[k]) / std::abs(expected[k]), 1e-3) << c.type;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EveryType, UnbalancedFaultCurrent,
                         ::testing::Values(TypeCase{"ag", "ag", 0}, TypeCase{"bg", "ag", 1},
                                           TypeCase{"cg", "ag", 2}, TypeCase{"bc", "bc", 0},
                                           TypeCase{"ca", "bc", 1}, TypeCase{"ab", "bc", 2},
                                           TypeCase{"bcg", "bcg", 0}, TypeCase{"cag", "bcg", 1},
                                           TypeCase{"abg", "bcg", 2}, TypeCase{"abc", "abc", 0}),
                         [](const auto& p) { return p.param.type; });

// A line with charging, its zero-sequence charging given or by default (0.6·b): the phases'
// capacitors to ground (b0/2) and between each other ((b − b0)/6) at each end.
TEST(UnbalancedFault, ALineWithItsZeroSequenceChargingMatchesTheSequenceNetworks) {
  for (const auto& [b0_set, b0] :
       {std::pair{std::string("branch.l.b0_pu=0.1"), 0.1}, std::pair{std::string(), 0.6 * 0.4}}) {
    std::vector<std::string> set{"branch.l.b_pu=0.4"};
    if (!b0_set.empty()) set.push_back(b0_set);
    const Thevenin3 th = thevenin(0.4, b0);
    for (const std::string type : {"ag", "bc", "bcg", "abc"}) {
      const std::array<Complex, 3> expected = closed_form(type, 0.0, 0.0, th);
      const std::array<Complex, 3> got = fundamental(run(type, 0.0, 0.0, 10.0, 0.3, set));
      double peak = 0.0;
      for (const Complex& x : expected) peak = std::max(peak, std::abs(x));
      for (int k = 0; k < 3; ++k)
        EXPECT_LT(std::abs(got[k] - expected[k]), 1e-3 * peak)
            << type << " b0 " << b0 << " phase "
            << "abc"[k] << ": EMT " << got[k] << " closed form " << expected[k];
    }
  }
  // The charging is seen: without it the line-to-ground current differs by more than 1e-2.
  const Complex without = closed_form("ag", 0.0, 0.0)[0];
  EXPECT_GT(std::abs(closed_form("ag", 0.0, 0.0, thevenin(0.4, 0.1))[0] - without),
            1e-2 * std::abs(without));
}

// The fault channels FAULT.i_a_pu, i_b_pu, i_c_pu: the one-cycle rms of each phase current on
// the system base, the magnitude of the closed form's phasor once the DC offset has decayed, 0
// in a healthy phase and after the interruption.
TEST(UnbalancedFault, TheFaultChannelsAreTheOneCycleRmsPhaseCurrents) {
  const Scenario s =
      parse_scenario(scenario_text("bcg", Complex(0.01, 0.02), Complex(0.05, 0.01), 0.25, 0.35),
                     "unbalanced.toml");
  const SimulationResult r = simulate_emt(s);
  const TimeSeries& ts = r.series;
  const std::array<Complex, 3> expected =
      closed_form("bcg", Complex(0.01, 0.02), Complex(0.05, 0.01));
  auto at = [&](double t, const char* col) {
    for (const auto& row : ts.rows)
      if (std::fabs(row[0] - t) < 1e-9) return row[ts.col(col)];
    ADD_FAILURE() << "no row at " << t;
    return 0.0;
  };
  const char* cols[3] = {"f1.i_a_pu", "f1.i_b_pu", "f1.i_c_pu"};
  for (int k = 0; k < 3; ++k) {
    // On the fault (applied at 0.02 s) after the DC offset: 0.26 s.
    EXPECT_NEAR(at(0.26, cols[k]), std::abs(expected[k]), 1e-3 * std::abs(expected[1])) << cols[k];
    // Before it and a cycle after its last phase opened (cleared at 0.27 s, within a cycle); the
    // meter's running sums leave a square root of their rounding (1e-7).
    EXPECT_EQ(at(0.01, cols[k]), 0.0) << cols[k];
    EXPECT_NEAR(at(0.34, cols[k]), 0.0, 1e-6) << cols[k];
  }
}

// The sequence data matter: the same line-to-ground fault without the zero-sequence data (z0 =
// z everywhere: the source's z0 left out, the line's given as z) is another current, which the
// closed form with Z0 = Z1 predicts.
TEST(UnbalancedFault, TheZeroSequenceImpedanceSetsTheLineToGroundCurrent) {
  const std::array<Complex, 3> got = fundamental(
      run("ag", 0.0, 0.0, 10.0, 0.3, {"source.s.z0_pu=" + pu(kZs), "branch.l.z0_pu=" + pu(kZl)}));
  const Thevenin3 th = thevenin();
  const Complex expected = 3.0 * th.e / (3.0 * th.z1);
  const Complex with_z0 = closed_form("ag", 0.0, 0.0)[0];
  EXPECT_LT(std::abs(got[0] - expected) / std::abs(expected), 0.01) << got[0] << " " << expected;
  // The two differ by far more than the tolerance: the test above sees z0.
  EXPECT_GT(std::abs(with_z0 - expected) / std::abs(expected), 0.2);
}

// Interruption: each phase's switch opens at its own current's zero after the clearing command,
// not at the command: the current just before it stops is near zero, and the phases stop at
// different instants. With emt_interruption = "instant" they all stop at the command.
struct Opening {
  double t_stop;    // the first sample from which the phase's current is 0 for good
  double i_before;  // the last non-zero sample, relative to the phase's on-fault amplitude
};
std::array<Opening, 3> openings(const std::vector<Sample>& s, double t_clear) {
  std::array<Opening, 3> out{};
  for (int k = 0; k < 3; ++k) {
    double amp = 0.0;
    for (const Sample& x : s)
      if (x.t > t_clear - 1.0 / kF && x.t <= t_clear) amp = std::max(amp, std::fabs(x.i[k]));
    std::size_t last = 0;
    for (std::size_t n = 0; n < s.size(); ++n)
      if (s[n].i[k] != 0.0) last = n;
    out[k] = {last + 1 < s.size() ? s[last + 1].t : -1.0,
              amp > 0.0 ? std::fabs(s[last].i[k]) / amp : 0.0};
  }
  return out;
}

TEST(UnbalancedFault, EachPhaseOpensAtItsOwnCurrentZero) {
  const double t_clear = 0.02 + 0.1;
  for (const std::string type : {"abg", "abc", "cag"}) {
    const std::vector<Sample> s = run(type, Complex(0.0, 0.0), Complex(0.02, 0.0), 0.1, 0.2);
    const std::array<Opening, 3> o = openings(s, t_clear);
    std::vector<double> stops;
    for (int k = 0; k < 3; ++k) {
      if (type != "abc" && k == (type == "abg" ? 2 : 1)) continue;  // the healthy phase
      EXPECT_GT(o[k].t_stop, t_clear) << type << " phase "
                                      << "abc"[k];
      EXPECT_LT(o[k].t_stop, t_clear + 1.0 / kF) << type << " phase "
                                                 << "abc"[k];
      // Landed on the zero: a hundredth of the amplitude at most in the step before.
      EXPECT_LT(o[k].i_before, 0.01) << type << " phase "
                                     << "abc"[k];
      stops.push_back(o[k].t_stop);
    }
    std::sort(stops.begin(), stops.end());
    for (std::size_t k = 1; k < stops.size(); ++k)
      EXPECT_GT(stops[k] - stops[k - 1], 1e-3) << type << ": phases opened together";
  }
  // The instant opening stops every phase at the command, whatever its current.
  const std::vector<Sample> s = run("abg", Complex(0.0, 0.0), Complex(0.02, 0.0), 0.1, 0.2,
                                    {"fault.f1.emt_interruption=instant"});
  const std::array<Opening, 3> o = openings(s, t_clear);
  EXPECT_NEAR(o[0].t_stop, t_clear, 1e-4);
  EXPECT_NEAR(o[1].t_stop, t_clear, 1e-4);
  EXPECT_GT(std::max(o[0].i_before, o[1].i_before), 0.3);
}

// The coupled R-L with z0 = z is the three uncoupled R-L it then is (the companion model of the
// matrix reduces to the scalar one), under both rules; with z0 ≠ z a zero-sequence voltage
// drives the current z0 sets: i0 = v0/z0 in steady state.
TEST(EmtCoupledRl, EqualsUncoupledPhasesWhenZ0EqualsZ) {
  const double w = 2.0 * kPi * kF, r = 0.02, l = 0.15 / w, h = 20e-6;
  EmtCircuit coupled(3), plain(3);
  EmtCircuit::Matrix3 rm{}, lm{};
  for (int k = 0; k < 3; ++k) {
    rm[k][k] = r;
    lm[k][k] = l;
  }
  for (int k = 0; k < 3; ++k) {
    const double phase = -k * 2.0 * kPi / 3.0 + 0.4;
    coupled.add_source(k, 1e-6, 0.0, [=](double t) { return std::cos(w * t + phase); });
    plain.add_source(k, 1e-6, 0.0, [=](double t) { return std::cos(w * t + phase); });
  }
  const int g = coupled.add_coupled_rl({0, 1, 2}, {-1, -1, -1}, rm, lm);
  int el[3];
  for (int k = 0; k < 3; ++k) el[k] = plain.add_series_rl(k, -1, r, l);
  coupled.initialize(0.0, {0.0, 0.0, 0.0});
  plain.initialize(0.0, {0.0, 0.0, 0.0});
  double worst = 0.0;
  for (int n = 0; n < 2000; ++n) {
    const Integration rule = n % 100 < 2 ? Integration::kBackwardEuler : Integration::kTrapezoidal;
    coupled.step(h, rule);
    plain.step(h, rule);
    for (int k = 0; k < 3; ++k)
      worst = std::max(worst, std::fabs(coupled.coupled_current(g, k) - plain.current(el[k])));
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(EmtCoupledRl, AZeroSequenceVoltageDrivesTheZeroSequenceCurrent) {
  // v_a = v_b = v_c = cos(ωt): a pure zero-sequence set on a coupled R-L to ground with
  // self (z0 + 2z)/3 and mutual (z0 − z)/3: each phase carries cos(ωt − arg z0)/|z0|.
  const double w = 2.0 * kPi * kF, h = 20e-6;
  const Complex z1{0.02, 0.15}, z0{0.06, 0.45};
  const Complex self = (z0 + 2.0 * z1) / 3.0, mutual = (z0 - z1) / 3.0;
  EmtCircuit::Matrix3 rm{}, lm{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      rm[i][j] = (i == j ? self : mutual).real();
      lm[i][j] = (i == j ? self : mutual).imag() / w;
    }
  EmtCircuit c(3);
  for (int k = 0; k < 3; ++k) c.add_source(k, 1e-7, 0.0, [=](double t) { return std::cos(w * t); });
  const int g = c.add_coupled_rl({0, 1, 2}, {-1, -1, -1}, rm, lm);
  const Complex i0 = 1.0 / z0;  // the steady state's phasor, started at it
  c.set_coupled_initial_currents(g, {i0.real(), i0.real(), i0.real()});
  c.initialize(0.0, {1.0, 1.0, 1.0});
  double worst = 0.0;
  for (int n = 0; n < 5000; ++n) {
    c.step(h);
    const double exact = std::real(i0 * std::polar(1.0, w * c.t()));
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::fabs(c.coupled_current(g, k) - exact));
  }
  EXPECT_LT(worst, 1e-3 * std::abs(i0));
  // With z0 = z it would be 1/|z1|, three times as large: the coupling is seen.
  EXPECT_GT(1.0 / std::abs(z1), 2.5 * std::abs(i0));
}

// Refusals of the EMT engine: a negative-sequence impedance other than z (no passive element
// has it), a zero-sequence charging above b, zero-sequence data on a transformer.
TEST(UnbalancedFault, TheEmtEngineRefusesWhatItCannotRepresent) {
  const std::string base = scenario_text("ag", 0.0, 0.0, 10.0, 0.05);
  for (const auto& [set, key] :
       {std::pair{std::string("source.s.z2_pu=[0.01, 0.2]"), std::string("source.s.z2_pu")},
        std::pair{std::string("branch.l.b0_pu=0.2"), std::string("branch.l.b0_pu")},
        std::pair{std::string("branch.l.tap_ratio=1.05"), std::string("branch.l.z0_pu")}}) {
    const Scenario s = parse_scenario(base, "unbalanced.toml", {set});
    try {
      simulate_emt(s);
      ADD_FAILURE() << set << " was not refused";
    } catch (const InputError& e) {
      EXPECT_EQ(e.key(), key) << e.what();
    }
  }
}

}  // namespace
}  // namespace ibrsim
