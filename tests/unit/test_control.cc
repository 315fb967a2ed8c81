#include <cmath>

#include <gtest/gtest.h>

#include "control/lvrt.h"
#include "control/pll.h"
#include "core/complex.h"

namespace ibrsim {
namespace {

// Case 1 converter: I_max = 1, K_q = 1.5, U_low = 0.9, I_cd,ref = 0.833.
LvrtParams case1_lvrt() {
  LvrtParams p;
  p.k_q = 1.5;
  p.u_low_pu = 0.9;
  return p;
}
const CurrentRefs kCase1Refs{1.0, 0.833, 0.0};

TEST(Lvrt, SaturationThresholdIsUlowMinusImaxOverKq) {
  EXPECT_NEAR(lvrt_saturation_threshold_pu(case1_lvrt(), kCase1Refs), 0.9 - 1.0 / 1.5, 1e-15);
}

TEST(Lvrt, BelowTheThresholdTheQAxisCurrentSaturates) {
  // U = 0.1 < 0.2333: I_cq = −I_max, I_cd = min(√(1 − 1), 0.833) = 0.
  const DqCurrent i = lvrt_current(0.1, case1_lvrt(), kCase1Refs);
  EXPECT_DOUBLE_EQ(i.q, -1.0);
  EXPECT_DOUBLE_EQ(i.d, 0.0);
}

TEST(Lvrt, AboveTheThresholdTheQAxisCurrentIsProportional) {
  // U = 0.5: I_cq = −1.5·0.4 = −0.6; I_cd = min(√(1 − 0.36), 0.833) = 0.8 (eq. 2 corrected).
  DqCurrent i = lvrt_current(0.5, case1_lvrt(), kCase1Refs);
  EXPECT_NEAR(i.q, -0.6, 1e-15);
  EXPECT_NEAR(i.d, 0.8, 1e-15);
  // U = 0.8: I_cq = −0.15; √(1 − 0.0225) = 0.98869 > 0.833, so I_cd = I_cd,ref.
  i = lvrt_current(0.8, case1_lvrt(), kCase1Refs);
  EXPECT_NEAR(i.q, -0.15, 1e-15);
  EXPECT_NEAR(i.d, 0.833, 1e-15);
  // Just either side of U_low − I_max/K_q the law is continuous.
  const double th = 0.9 - 1.0 / 1.5;
  EXPECT_NEAR(lvrt_current(th - 1e-9, case1_lvrt(), kCase1Refs).q,
              lvrt_current(th + 1e-9, case1_lvrt(), kCase1Refs).q, 1e-8);
}

TEST(Lvrt, ModeSelectsTheLaw) {
  const LvrtParams p = case1_lvrt();
  // LVRT inactive: the references.
  DqCurrent i = converter_current(0.5, 0.3, {false, false}, p, kCase1Refs);
  EXPECT_DOUBLE_EQ(i.d, 0.833);
  EXPECT_DOUBLE_EQ(i.q, 0.0);
  // Strategy none never engages the law.
  LvrtParams none = p;
  none.strategy = LvrtStrategy::kNone;
  i = converter_current(0.5, 0.3, {true, false}, none, kCase1Refs);
  EXPECT_DOUBLE_EQ(i.d, 0.833);
  EXPECT_EQ(static_mode(0.5, none).lvrt_active, false);
}

TEST(Lvrt, DecoupledRotationMakesPowersIdeal) {
  // Eq. (8) at θ_v = 30° with I' = (0.8, −0.6):
  //   I_cd = 0.8·cos30 + 0.6·sin30 = 0.99282, I_cq = −0.6·cos30 + 0.8·sin30 = −0.11962.
  const double th = deg_to_rad(30.0);
  const DqCurrent i = rotate_by_theta_v({0.8, -0.6}, th);
  EXPECT_NEAR(i.d, 0.8 * std::sqrt(3.0) / 2.0 + 0.3, 1e-14);
  EXPECT_NEAR(i.q, -0.6 * std::sqrt(3.0) / 2.0 + 0.4, 1e-14);
  // Eq. (10): with U = 1, P = I_cd·U_cd + I_cq·U_cq = I'_cd, Q = I_cd·U_cq − I_cq·U_cd = −I'_cq.
  const double ucd = std::cos(th), ucq = std::sin(th);
  EXPECT_NEAR(i.d * ucd + i.q * ucq, 0.8, 1e-14);
  EXPECT_NEAR(i.d * ucq - i.q * ucd, 0.6, 1e-14);
  const DqCurrent m = converter_current(0.5, th, {true, true}, case1_lvrt(), kCase1Refs);
  EXPECT_NEAR(m.d, i.d, 1e-14);
  EXPECT_NEAR(m.q, i.q, 1e-14);
}

TEST(LvrtLogic, DecoupledActivatesAfterTheDelayAndReleasesWhenAligned) {
  LvrtParams p = case1_lvrt();
  p.strategy = LvrtStrategy::kDecoupled;
  p.activation_delay_s = 0.1;
  LvrtLogic logic;
  settle_lvrt_logic(logic, p, 0.10, 0.2, 0.5);  // fault: LVRT entry
  EXPECT_TRUE(logic.mode.lvrt_active);
  EXPECT_FALSE(logic.mode.decoupled_active);
  settle_lvrt_logic(logic, p, 0.15, 0.2, 0.5);
  EXPECT_FALSE(logic.mode.decoupled_active);
  settle_lvrt_logic(logic, p, 0.20, 0.2, 0.5);  // t_act elapsed
  EXPECT_TRUE(logic.mode.decoupled_active);
  settle_lvrt_logic(logic, p, 0.30, 1.0, 0.5);  // voltage back: LVRT exits
  EXPECT_FALSE(logic.mode.lvrt_active);
  EXPECT_TRUE(logic.mode.decoupled_active);  // compensation stays while θ_v is large
  // |θ_v| inside the 1° band: the release hold (0.02 s) starts; leaving the band stops it.
  settle_lvrt_logic(logic, p, 0.40, 1.0, deg_to_rad(0.5));
  EXPECT_TRUE(logic.mode.decoupled_active);
  EXPECT_DOUBLE_EQ(logic.in_band_since_s, 0.40);
  settle_lvrt_logic(logic, p, 0.41, 1.0, deg_to_rad(-3.0));  // a swing through zero
  EXPECT_TRUE(std::isnan(logic.in_band_since_s));
  settle_lvrt_logic(logic, p, 0.42, 1.0, deg_to_rad(-0.5));
  settle_lvrt_logic(logic, p, 0.43, 1.0, deg_to_rad(0.2));
  EXPECT_TRUE(logic.mode.decoupled_active);  // 0.01 s of the 0.02 s hold
  settle_lvrt_logic(logic, p, 0.44, 1.0, deg_to_rad(0.1));
  EXPECT_FALSE(logic.mode.decoupled_active);
  EXPECT_TRUE(std::isnan(logic.in_band_since_s));
}

TEST(LvrtLogic, WithoutAReleaseHoldTheBandEntryReleases) {
  LvrtParams p = case1_lvrt();
  p.strategy = LvrtStrategy::kDecoupled;
  p.release_hold_s = 0.0;
  LvrtLogic logic;
  settle_lvrt_logic(logic, p, 0.10, 0.2, 0.5);
  settle_lvrt_logic(logic, p, 0.20, 0.2, 0.5);
  settle_lvrt_logic(logic, p, 0.30, 1.0, 0.5);
  EXPECT_TRUE(logic.mode.decoupled_active);
  // The level check acts 1 % inside the band's edge (a guard's instant is the edge itself).
  settle_lvrt_logic(logic, p, 0.31, 1.0, deg_to_rad(0.995));
  EXPECT_TRUE(logic.mode.decoupled_active);
  settle_lvrt_logic(logic, p, 0.32, 1.0, deg_to_rad(-0.98));
  EXPECT_FALSE(logic.mode.decoupled_active);
}

TEST(LvrtLogic, AtClearingActivationAndTraditionalNeverDecouples) {
  LvrtParams p = case1_lvrt();
  p.strategy = LvrtStrategy::kDecoupled;
  p.activation = DecoupledActivation::kAtClearing;
  LvrtLogic logic;
  settle_lvrt_logic(logic, p, 0.10, 0.2, 0.5);
  settle_lvrt_logic(logic, p, 0.24, 0.2, 0.5);
  EXPECT_FALSE(logic.mode.decoupled_active);
  EXPECT_TRUE(lvrt_fault_cleared(logic, p));  // the clearing instant, LVRT still active
  EXPECT_TRUE(logic.mode.decoupled_active);
  EXPECT_FALSE(lvrt_fault_cleared(logic, p));  // once only
  LvrtParams t = case1_lvrt();
  LvrtLogic tl;
  settle_lvrt_logic(tl, t, 0.1, 0.2, 0.5);
  settle_lvrt_logic(tl, t, 0.5, 0.2, 0.5);
  EXPECT_TRUE(tl.mode.lvrt_active);
  EXPECT_FALSE(tl.mode.decoupled_active);
}

TEST(LvrtLogic, ExitHoldAndHysteresis) {
  LvrtParams p = case1_lvrt();
  p.exit_hysteresis_pu = 0.02;
  p.exit_hold_s = 0.05;
  LvrtLogic l;
  settle_lvrt_logic(l, p, 0.0, 0.5, 0.0);
  settle_lvrt_logic(l, p, 0.1, 0.91, 0.0);  // above U_low, inside the band
  EXPECT_TRUE(l.mode.lvrt_active);
  settle_lvrt_logic(l, p, 0.2, 0.93, 0.0);  // above the band: hold starts
  EXPECT_TRUE(l.mode.lvrt_active);
  settle_lvrt_logic(l, p, 0.26, 0.93, 0.0);
  EXPECT_FALSE(l.mode.lvrt_active);
}

TEST(LvrtLogic, ZeroDelayActivatesWithTheEntryAndLevelsHaveAMargin) {
  LvrtParams p = case1_lvrt();
  p.strategy = LvrtStrategy::kDecoupled;
  p.activation_delay_s = 0.0;
  LvrtLogic l;
  // Exactly at U_low, or within the margin below it: a threshold just located, not crossed.
  settle_lvrt_logic(l, p, 0.1, p.u_low_pu, 0.0);
  settle_lvrt_logic(l, p, 0.1, p.u_low_pu - 0.5 * kLvrtLevelMargin, 0.0);
  EXPECT_FALSE(l.mode.lvrt_active);
  // Below it: entry, and with t_act = 0 the compensation at the same instant.
  settle_lvrt_logic(l, p, 0.1, 0.5, 0.0);
  EXPECT_TRUE(l.mode.lvrt_active);
  EXPECT_TRUE(l.mode.decoupled_active);
  // Back exactly at the exit level: still active; above it: exit, and aligned: the release
  // hold starts, and a level check at its end (timers count from the margin before) releases.
  settle_lvrt_logic(l, p, 0.2, lvrt_exit_level_pu(p), 0.0);
  EXPECT_TRUE(l.mode.lvrt_active);
  settle_lvrt_logic(l, p, 0.2, 1.0, 0.0);
  EXPECT_FALSE(l.mode.lvrt_active);
  EXPECT_TRUE(l.mode.decoupled_active);
  settle_lvrt_logic(l, p, 0.2 + p.release_hold_s - 0.5 * kLvrtLevelMargin, 1.0, 0.0);
  EXPECT_FALSE(l.mode.decoupled_active);
}

TEST(Pll, Equation1Derivatives) {
  const PllParams p{20.0, 1000.0};
  const PllState s{0.3, 5.0};
  // ω = K_p·U_cq + x_i = 20·0.1 + 5 = 7; dx_i/dt = 1000·0.1 = 100.
  const PllDerivative d = pll_derivative(p, s, 0.1);
  EXPECT_DOUBLE_EQ(d.d_delta, 7.0);
  EXPECT_DOUBLE_EQ(d.d_integrator, 100.0);
  // PLL frame: U_c = 1∠40°, δ = 10° -> θ_v = 30°, U_cq = sin 30°.
  const Complex u = std::polar(1.0, deg_to_rad(40.0));
  EXPECT_NEAR(rad_to_deg(theta_v_rad(u, deg_to_rad(10.0))), 30.0, 1e-12);
  EXPECT_NEAR(to_pll_frame(u, deg_to_rad(10.0)).imag(), 0.5, 1e-12);
}

TEST(Pll, StiffGridPoles) {
  // s² + 20 s + 1000 = 0 -> s = −10 ± j30.
  const PllPoles p = pll_poles_stiff_grid({20.0, 1000.0}, 1.0);
  EXPECT_NEAR(p.s1.real(), -10.0, 1e-12);
  EXPECT_NEAR(std::fabs(p.s1.imag()), 30.0, 1e-12);
  EXPECT_NEAR(p.s2.real(), -10.0, 1e-12);
}

}  // namespace
}  // namespace ibrsim
