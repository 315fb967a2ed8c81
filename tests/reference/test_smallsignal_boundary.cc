// Issue #27 (small-signal analysis), the stability boundary: as the short-circuit ratio of the
// Case 1 circuit falls (Z_c = k·(1 + j) grows), the least-damped mode crosses the imaginary axis
// at the SCR where a long RMS run after a small disturbance first fails to settle, within 2 %
// in SCR. The converter has Case 3's DC-link model: its DC-voltage loop's pair falls onto the
// real axis as the grid weakens and one real eigenvalue crosses zero (the power the current
// delivers stops rising with it) while the steady state still exists. (Without the DC link the
// PLL's pair, Re λ ≈ −K_p·u_gd/2, reaches the axis only where the steady state itself ends:
// cases/studies/case1_smallsignal_pll_scr.toml.)
#include <cmath>
#include <complex>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "common.h"
#include "core/error.h"
#include "rms/rms_engine.h"
#include "studies/smallsignal.h"

namespace ibrsim {
namespace {

using namespace test_support;
using Cx = std::complex<double>;

constexpr double kRun_s = 60.0;

std::vector<std::string> sets(double k) {
  return {fmt::format("branch.zc.z_pu=[{}, {}]", k, k),
          "converter.gfl.dc_link={u_dc_kv=640.0, c_uf=100.0, kp=2.0, ki=20.0}",
          // The small disturbance: a j10 pu fault at the load bus for 5 ms (a dip of ~1 %).
          "fault.f1.z_ohm=[0.0, 5290.0]", "fault.f1.duration_s=0.005",
          fmt::format("simulation.t_end_s={}", kRun_s), "simulation.output_step_s=0.01"};
}

// The SCR at the PCC: (S_b/S_c)/|Z_c + Z_g ∥ Z_l| with Case 1's Z_g = j0.1, Z_l = 0.495 + j0.0495.
double scr(double k) {
  const Cx zg(0.0, 0.1), zl(0.495, 0.0495);
  return (100.0 / 120.0) / std::abs(Cx(k, k) + zg * zl / (zg + zl));
}

double max_real_part(double k) {
  const SmallSignalResult r = small_signal(paper("case1", sets(k)), {});
  EXPECT_TRUE(r.equilibrium) << k;
  double m = -std::numeric_limits<double>::infinity();
  for (const Mode& md : r.eigen.modes)
    if (!md.zero) m = std::max(m, md.lambda.real());
  return m;
}

// Settled: synchronism kept, no LVRT, and δ_c's deviation from its pre-fault value over the
// last tenth of the run below a tenth of its largest deviation.
bool settles(double k) {
  SimulationResult r;
  try {
    r = simulate_rms(paper("case1", sets(k)), {});
  } catch (const NumericalError&) {
    return false;
  }
  if (r.summary["synchronism"] != "kept") return false;
  const auto t = r.series.column("t_s"), d = r.series.column("gfl.delta_deg"),
             lvrt = r.series.column("gfl.lvrt_active");
  double peak = 0.0, tail = 0.0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (lvrt[i] != 0.0) return false;
    const double dev = std::fabs(d[i] - d.front());
    peak = std::max(peak, dev);
    if (t[i] >= 0.9 * kRun_s) tail = std::max(tail, dev);
  }
  return peak > 0.0 && tail < 0.1 * peak;
}

TEST(SmallSignalBoundary, Case1CrossingMatchesTheTimeDomain) {
  double lo = 0.78, hi = 0.84;  // SCR 0.72 and 0.66
  ASSERT_LT(max_real_part(lo), 0.0);
  ASSERT_GT(max_real_part(hi), 0.0);
  ASSERT_TRUE(settles(lo));
  ASSERT_FALSE(settles(hi));
  // Where the least-damped mode crosses the axis.
  double a = lo, b = hi;
  for (int i = 0; i < 30; ++i) {
    const double m = 0.5 * (a + b);
    (max_real_part(m) < 0.0 ? a : b) = m;
  }
  const double k_ss = 0.5 * (a + b);
  // Where a long run first fails to settle.
  a = lo;
  b = hi;
  for (int i = 0; i < 10; ++i) {
    const double m = 0.5 * (a + b);
    (settles(m) ? a : b) = m;
  }
  const double k_td = 0.5 * (a + b);
  const double scr_ss = scr(k_ss), scr_td = scr(k_td);
  EXPECT_NEAR(scr_td, scr_ss, 0.02 * scr_ss)
      << "small-signal crossing at SCR " << scr_ss << " (Z_c = " << k_ss << "·(1+j)), the time "
      << "domain's at SCR " << scr_td << " (" << k_td << ")";
  // Just above the crossing the least-damped mode is a lightly damped pair close to the axis;
  // just below, a real eigenvalue in the right half-plane.
  const SmallSignalResult above = small_signal(paper("case1", sets(k_ss - 0.002)), {});
  const Mode& ma = above.eigen.modes[static_cast<std::size_t>(above.least.front())];
  EXPECT_LT(ma.lambda.real(), 0.0);
  EXPECT_GT(ma.lambda.real(), -0.2);
  const SmallSignalResult below = small_signal(paper("case1", sets(k_ss + 0.002)), {});
  const Mode& mb = below.eigen.modes[static_cast<std::size_t>(below.least.front())];
  EXPECT_GT(mb.lambda.real(), 0.0);
  EXPECT_EQ(mb.lambda.imag(), 0.0);
  // The DC link takes part in it.
  bool dc = false;
  for (std::size_t q = 0; q < mb.participation.size(); ++q)
    dc = dc || (below.states[q].variable == "u_dc" && mb.participation[q] > 0.1);
  EXPECT_TRUE(dc);
}

}  // namespace
}  // namespace ibrsim
