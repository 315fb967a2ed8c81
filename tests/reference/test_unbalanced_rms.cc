// Issue #26 (unbalanced faults), the RMS engine's part: on a Thevenin source with its own z2 and
// z0, a line with its z0 and a grounded-wye load, every fault type's phase currents (the
// FAULT.i_a_pu... channels) and the sequence voltages at the fault bus and at the source's bus
// (DEVICE.u1_pu, u2_pu, u0_pu of two converters that inject nothing) equal the sequence-network
// solution of SPEC.md §2b within 0.1 % (the tolerance), bolted and with z_f and z_g, in
// both network formulations; and the source's z0 is seen.
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/complex.h"
#include "core/simulation_result.h"
#include "io/scenario.h"
#include "rms/rms_engine.h"

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);  // a = e^{j2π/3}
const Complex kE{1.0, 0.0};
const Complex kZs{0.01, 0.10}, kZs2{0.015, 0.12}, kZs0{0.02, 0.25};
const Complex kZl{0.02, 0.15}, kZl0{0.06, 0.45}, kZload{1.0, 0.3};

std::string pu(Complex z) {
  return fmt::format("[{}, {}]", z.real(), z.imag());
}

// Two converters with no reference current and an LVRT threshold below every on-fault voltage:
// they inject nothing and only measure (their u1, u2, u0 channels).
std::string scenario_text(const std::string& type, Complex zf, Complex zg) {
  std::string text = fmt::format(
      "[system]\ns_base_mva = 100\nu_base_kv = 230\nf_hz = 50\n"
      "[source.s]\nbus = \"src\"\nu_pu = 1.0\nz_pu = {}\nz2_pu = {}\nz0_pu = {}\n"
      "[branch.l]\nfrom = \"src\"\nto = \"f\"\nz_pu = {}\nz0_pu = {}\nb0_pu = 0.0\n"
      "[load.ld]\nbus = \"f\"\nz_pu = {}\n"
      "[fault.f1]\nbus = \"f\"\ntype = \"{}\"\nz_pu = {}\nstart_s = 0.02\nduration_s = 0.1\n",
      pu(kZs), pu(kZs2), pu(kZs0), pu(kZl), pu(kZl0), pu(kZload), type, pu(zf));
  if (type != "ab" && type != "bc" && type != "ca") text += "z_ground_pu = " + pu(zg) + "\n";
  for (const char* bus : {"f", "src"})
    text += fmt::format(
        "[converter.c_{}]\nbus = \"{}\"\ns_mva = 100\ni_max_pu = 1.0\ni_d_ref_pu = 0.0\n"
        "i_q_ref_pu = 0.0\npll = {{ kp = 20.0, ki = 1000.0 }}\n"
        "lvrt = {{ strategy = \"traditional\", u_low_pu = 0.05, k_q = 1.0 }}\n",
        bus, bus);
  text += "[simulation]\nt_end_s = 0.2\n";
  return text;
}

Complex par(Complex a, Complex b) {
  return a * b / (a + b);
}

struct Expected {
  std::array<double, 3> i_abc;
  double u1, u2, u0;        // at the fault bus
  double u1_s, u2_s, u0_s;  // at the source's bus
};

// The sequence networks by hand: Thevenin E' and Z1, Z2, Z0 at f; the fault's sequence
// currents in the frame of its symmetric phase k, rotated back (X1 = a^k·X1', X2 = a^{-k}·X2').
Expected closed_form(const std::string& type, Complex z, Complex zg) {
  const Complex e1 = kE * kZload / (kZs + kZl + kZload);
  const Complex z1 = par(kZs + kZl, kZload), z2 = par(kZs2 + kZl, kZload),
                z0 = par(kZs0 + kZl0, kZload);
  Complex i1, i2, i0;
  int k = 0;
  if (type == "bg" || type == "ca" || type == "cag") k = 1;
  if (type == "cg" || type == "ab" || type == "abg") k = 2;
  const Complex er = e1 * std::pow(std::conj(kA), k);
  if (type.size() == 2 && type[1] == 'g') {  // line to ground
    i1 = i2 = i0 = er / (z1 + z2 + z0 + 3.0 * (z + zg));
  } else if (type.size() == 2) {  // line to line
    i1 = er / (z1 + z2 + 2.0 * z);
    i2 = -i1;
    i0 = 0.0;
  } else {  // two lines to ground
    const Complex a1 = z1 + z, a2 = z2 + z, a0 = z0 + z + 3.0 * zg;
    const Complex den = a1 * (a2 + a0) + a2 * a0;
    i1 = er * (a2 + a0) / den;
    i2 = -er * a0 / den;
    i0 = -er * a2 / den;
  }
  const Complex r = std::pow(kA, k);
  i1 *= r;
  i2 *= std::conj(r);
  const Complex a2 = kA * kA;
  Expected x;
  x.i_abc = {std::abs(i0 + i1 + i2), std::abs(i0 + a2 * i1 + kA * i2),
             std::abs(i0 + kA * i1 + a2 * i2)};
  x.u1 = std::abs(e1 - z1 * i1);
  x.u2 = std::abs(z2 * i2);
  x.u0 = std::abs(z0 * i0);
  // At src: the positive sequence from the source through the line; the others by the current
  // division of the fault's injection (the converters are open in every sequence).
  const Complex v1f = e1 - z1 * i1;
  x.u1_s = std::abs(kE - kZs * (kE - v1f) / (kZs + kZl));
  x.u2_s = std::abs(z2 * i2 * kZs2 / (kZs2 + kZl));
  x.u0_s = std::abs(z0 * i0 * kZs0 / (kZs0 + kZl0));
  return x;
}

double at(const SimulationResult& r, const std::string& col, double t) {
  const std::size_t c = r.series.col(col), tc = r.series.col("t_s");
  for (const auto& row : r.series.rows)
    if (std::fabs(row[tc] - t) < 1e-9) return row[c];
  ADD_FAILURE() << "no row at " << t;
  return 0.0;
}

void expect_rel(double got, double want, const std::string& what) {
  const double tol = 1e-3 * std::max(want, 1e-3);  // 0.1 %
  EXPECT_NEAR(got, want, tol) << what;
}

struct Case {
  Complex z, zg;
};

class UnbalancedRms : public ::testing::TestWithParam<std::string> {};

TEST_P(UnbalancedRms, FaultCurrentsAndSequenceVoltagesEqualTheSequenceNetworks) {
  const std::string type = GetParam();
  for (const Case& c : {Case{0.0, 0.0}, Case{{0.01, 0.03}, {0.05, 0.1}}}) {
    const Expected x = closed_form(type, c.z, c.zg);
    for (const std::string formulation : {"ports", "buses"}) {
      const Scenario s = parse_scenario(scenario_text(type, c.z, c.zg), "unbalanced.toml",
                                        {"simulation.rms_network=" + formulation});
      const SimulationResult r = simulate_rms(s);
      const std::string what = fmt::format("{} z={} {}", type, pu(c.z), formulation);
      const std::array<const char*, 3> ph = {"f1.i_a_pu", "f1.i_b_pu", "f1.i_c_pu"};
      for (int k = 0; k < 3; ++k) {
        const double got = at(r, ph[static_cast<std::size_t>(k)], 0.1);
        if (x.i_abc[static_cast<std::size_t>(k)] < 1e-9)
          EXPECT_LT(got, 1e-9) << what << " " << ph[static_cast<std::size_t>(k)];
        else
          expect_rel(got, x.i_abc[static_cast<std::size_t>(k)],
                     what + " " + ph[static_cast<std::size_t>(k)]);
      }
      expect_rel(at(r, "c_f.u1_pu", 0.1), x.u1, what + " u1");
      expect_rel(at(r, "c_f.u2_pu", 0.1), x.u2, what + " u2");
      expect_rel(at(r, "c_f.u0_pu", 0.1), x.u0, what + " u0");
      expect_rel(at(r, "c_src.u1_pu", 0.1), x.u1_s, what + " u1 at src");
      expect_rel(at(r, "c_src.u2_pu", 0.1), x.u2_s, what + " u2 at src");
      expect_rel(at(r, "c_src.u0_pu", 0.1), x.u0_s, what + " u0 at src");
      // The converters inject nothing; before and after the fault there is no current and no
      // negative or zero sequence.
      EXPECT_EQ(at(r, "c_f.p_mw", 0.1), 0.0);
      EXPECT_EQ(at(r, "f1.i_a_pu", 0.01) + at(r, "f1.i_b_pu", 0.15), 0.0);
      EXPECT_EQ(at(r, "c_f.u2_pu", 0.15), 0.0);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EveryType, UnbalancedRms,
                         ::testing::Values("ag", "bg", "cg", "ab", "bc", "ca", "abg", "bcg",
                                           "cag"));

// Without the source's zero-sequence impedance (z0 = z by default instead of 2.5·z) the
// line-to-ground current moves by more than 1 %: the test sees z0.
TEST(UnbalancedRmsSequenceData, TheLineToGroundCurrentSeesTheZeroSequence) {
  std::string text = scenario_text("ag", 0.0, 0.0);
  const std::string given = fmt::format("z0_pu = {}\n", pu(kZs0));
  ASSERT_NE(text.find(given), std::string::npos);
  text.replace(text.find(given), given.size(), "");
  const SimulationResult r = simulate_rms(parse_scenario(text, "unbalanced.toml"));
  const Expected x = closed_form("ag", 0.0, 0.0);
  EXPECT_GT(std::fabs(at(r, "f1.i_a_pu", 0.1) / x.i_abc[0] - 1.0), 0.01);
}

}  // namespace
}  // namespace ibrsim
