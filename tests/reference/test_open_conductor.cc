// Issue #26 item 1: open conductors in both engines, on a line between two Thevenin sources
// with different z, z2, z0 (docs/MODEL.md §16, "Open conductors"). Across the break each
// sequence sees the loop Z_k' = z_s,k + z_l,k + z_r,k, and with E_s − E_r driving the positive
// sequence (symmetric phase k: the open pole, or the closed one of two; X1' = a^-k·X1,
// X2' = a^k·X2):
//   one pole open    I1 = (E_s − E_r)/(Z1' + Z2'∥Z0'),  I2' = −I1'·Z0'/(Z2' + Z0'),
//                    I0' = −I1'·Z2'/(Z2' + Z0')
//   two poles open   I1 = I2' = I0' = (E_s − E_r)/(Z1' + Z2' + Z0')
// The RMS engine (both formulations) shows them through the sequence voltages at the two
// sources' buses (V1 = E_s − z_s1·I1, V2 = −z_s2·I2, V0 = −z_s0·I0 at s; the signs reversed at
// r), measured by converters that inject nothing; the EMT engine (a source's z2 = z there)
// through the poles' currents (EmtOptions::on_step), their fundamental over the last on-fault
// cycle.
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/complex.h"
#include "core/simulation_result.h"
#include "emt/emt_engine.h"
#include "io/scenario.h"
#include "rms/rms_engine.h"

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);
const Complex kEs = 1.0, kEr = std::polar(0.95, -0.35);
const Complex kZs1{0.01, 0.10}, kZs0{0.02, 0.25};
const Complex kZr1{0.02, 0.20}, kZr0{0.01, 0.40};
const Complex kZl1{0.02, 0.15}, kZl0{0.06, 0.45};

std::string pu(Complex z) {
  return fmt::format("[{}, {}]", z.real(), z.imag());
}

// z2 of the sources: their own (RMS), or z (EMT: a passive three-phase element has z2 = z).
std::string scenario_text(const std::string& type, Complex zs2, Complex zr2, bool meters) {
  std::string text = fmt::format(
      "[system]\ns_base_mva = 100\nu_base_kv = 230\nf_hz = 50\n"
      "[source.es]\nbus = \"s\"\nu_pu = {}\nangle_deg = 0.0\nz_pu = {}\nz2_pu = {}\nz0_pu = {}\n"
      "[source.er]\nbus = \"r\"\nu_pu = {}\nangle_deg = {}\nz_pu = {}\nz2_pu = {}\nz0_pu = {}\n"
      "[branch.l]\nfrom = \"s\"\nto = \"r\"\nz_pu = {}\nz0_pu = {}\nb0_pu = 0.0\n"
      "[fault.oc]\nbranch = \"l\"\ntype = \"{}\"\nstart_s = 0.02\nduration_s = 0.1\n",
      std::abs(kEs), pu(kZs1), pu(zs2), pu(kZs0), std::abs(kEr), rad_to_deg(std::arg(kEr)),
      pu(kZr1), pu(zr2), pu(kZr0), pu(kZl1), pu(kZl0), type);
  if (meters)
    for (const char* bus : {"s", "r"})
      text += fmt::format(
          "[converter.c_{}]\nbus = \"{}\"\ns_mva = 100\ni_max_pu = 1.0\ni_d_ref_pu = 0.0\n"
          "i_q_ref_pu = 0.0\npll = {{ kp = 20.0, ki = 1000.0 }}\n"
          "lvrt = {{ strategy = \"traditional\", u_low_pu = 0.05, k_q = 1.0 }}\n",
          bus, bus);
  text += "[simulation]\nt_end_s = 0.2\n";
  return text;
}

struct Type {
  std::string name;
  bool two_poles;
  int phase;  // the symmetric phase
};
const std::vector<Type> kTypes = {{"open_a", false, 0}, {"open_b", false, 1}, {"open_c", false, 2},
                                  {"open_bc", true, 0}, {"open_ca", true, 1}, {"open_ab", true, 2}};

// The closed forms: (I0, I1, I2) through the break.
std::array<Complex, 3> expected(const Type& t, Complex zs2, Complex zr2) {
  const Complex z1 = kZs1 + kZl1 + kZr1, z2 = zs2 + kZl1 + zr2, z0 = kZs0 + kZl0 + kZr0;
  const Complex zs = t.two_poles ? z2 + z0 : z2 * z0 / (z2 + z0);
  const Complex i1 = (kEs - kEr) / (z1 + zs);
  const Complex r = std::pow(kA, t.phase), i1r = std::conj(r) * i1;
  const Complex i2r = t.two_poles ? i1r : -i1r * z0 / (z2 + z0);
  const Complex i0r = t.two_poles ? i1r : -i1r * z2 / (z2 + z0);
  return {i0r, i1, std::conj(r) * i2r};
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

TEST(OpenConductorReference, RmsSequenceVoltagesEqualTheClosedFormsInBothFormulations) {
  const Complex zs2{0.015, 0.12}, zr2{0.025, 0.18};
  for (const Type& t : kTypes)
    for (const std::string formulation : {"ports", "buses"}) {
      const Scenario s = parse_scenario(scenario_text(t.name, zs2, zr2, true), "oc.toml",
                                        {"simulation.rms_network=" + formulation});
      const SimulationResult r = simulate_rms(s);
      const auto [i0, i1, i2] = expected(t, zs2, zr2);
      const std::string what = t.name + " " + formulation;
      const double on = 0.1;  // the fault is on from 0.02 s to 0.12 s
      const std::array<std::pair<std::string, double>, 6> checks = {{
          {"c_s.u1_pu", std::abs(kEs - kZs1 * i1)},
          {"c_s.u2_pu", std::abs(zs2 * i2)},
          {"c_s.u0_pu", std::abs(kZs0 * i0)},
          {"c_r.u1_pu", std::abs(kEr + kZr1 * i1)},
          {"c_r.u2_pu", std::abs(zr2 * i2)},
          {"c_r.u0_pu", std::abs(kZr0 * i0)},
      }};
      for (const auto& [col, want] : checks)
        EXPECT_NEAR(at(r.series, col, on), want, 1e-3 * want) << what << " " << col;
      // Before the fault and after its clearing (the poles reclosed) nothing is unbalanced.
      EXPECT_LT(at(r.series, "c_s.u2_pu", 0.01), 1e-9) << what;
      EXPECT_LT(at(r.series, "c_r.u0_pu", 0.15), 1e-9) << what;
      // An open conductor has no fault-current channels.
      EXPECT_THROW(r.series.col("oc.i_a_pu"), std::exception) << what;
    }
}

TEST(OpenConductorReference, EmtPoleCurrentsEqualTheClosedForms) {
  const double f_hz = 50.0, w0 = 2.0 * kPi * f_hz, t_end = 0.1,
               t0 = t_end - 1.0 / f_hz;  // on fault
  for (const Type& t : kTypes) {
    const Scenario s = parse_scenario(scenario_text(t.name, kZs1, kZr1, false), "oc.toml", {});
    std::array<Complex, 3> fund{};
    int n = 0;
    EmtOptions o;
    o.on_step = [&](double time, const std::vector<std::array<double, 3>>& i) {
      if (time <= t0 || time > t_end) return;
      ++n;
      for (std::size_t k = 0; k < 3; ++k) fund[k] += i[0][k] * std::polar(1.0, -w0 * time);
    };
    const SimulationResult run = simulate_emt(s, o);
    ASSERT_FALSE(run.series.rows.empty()) << t.name;
    ASSERT_GT(n, 100) << t.name;
    for (auto& x : fund) x *= 2.0 / static_cast<double>(n);  // the cosine amplitude
    // A phase's instantaneous value is Re(X_k·e^{jω0t}) in pu of the peak base (an rms phasor of
    // 1 pu is an amplitude-1 sinusoid): the fundamental found is the phasor X_k itself.
    const Complex a2 = kA * kA;
    const std::array<Complex, 3> seq = {(fund[0] + fund[1] + fund[2]) / 3.0,
                                        (fund[0] + kA * fund[1] + a2 * fund[2]) / 3.0,
                                        (fund[0] + a2 * fund[1] + kA * fund[2]) / 3.0};
    const auto want = expected(t, kZs1, kZr1);
    const double scale = std::abs(want[1]);
    for (std::size_t k = 0; k < 3; ++k) {
      std::printf("%s I%zu: EMT %.5f%+.5fj closed form %.5f%+.5fj\n", t.name.c_str(),
                  k == 0 ? 0 : k, seq[k].real(), seq[k].imag(), want[k].real(), want[k].imag());
      EXPECT_LT(std::abs(seq[k] - want[k]), 0.01 * scale) << t.name << " I" << k;
    }
  }
}

}  // namespace
}  // namespace ibrsim
