#include <cmath>

#include <gtest/gtest.h>

#include "analysis/metrics.h"
#include "devices/gfl_converter.h"
#include "devices/induction_motor.h"

namespace ibrsim {
namespace {

InductionMotorParams table3_motor() {
  InductionMotorParams m;  // Table III: X_m = 3.5, X_r = 0.12, R_r = 0.02, Z_s = j0.295
  m.s_mva = 400.0;
  return m;
}

TEST(InductionMotor, ImpedanceAtZeroAndUnitSlip) {
  const InductionMotorParams m = table3_motor();
  // s = 0: rotor branch open, Z = Z_s + jX_m.
  EXPECT_NEAR(std::abs(motor_impedance_pu(m, 0.0) - Complex(0.0, 0.295 + 3.5)), 0.0, 1e-12);
  // s = 1: Z = Z_s + jX_m ∥ (R_r + jX_r).
  const Complex zr{0.02, 0.12}, zm{0.0, 3.5};
  EXPECT_NEAR(std::abs(motor_impedance_pu(m, 1.0) - (Complex(0, 0.295) + zm * zr / (zm + zr))), 0.0,
              1e-12);
  // System base: 400 MVA on 100 MVA multiplies the admittance by 4.
  EXPECT_NEAR(
      std::abs(motor_admittance_system_pu(m, 0.02, 100.0) - 4.0 / motor_impedance_pu(m, 0.02)), 0.0,
      1e-12);
}

TEST(InductionMotor, TorqueIsTheAirGapPower) {
  const InductionMotorParams m = table3_motor();
  const double s = 0.03, v = 0.95;
  // Air-gap power = input power − stator copper loss (Z_s lossless here) = Re(V·conj(I)).
  const Complex i = v / motor_impedance_pu(m, s);
  EXPECT_NEAR(motor_electrical_torque_pu(m, s, v), (v * std::conj(i)).real(), 1e-12);
  // |I_r|²·R_r/s from the current divider.
  const Complex zr{m.r_r_pu / s, m.x_r_pu}, zm{0.0, m.x_m_pu};
  const Complex ir = i * zm / (zm + zr);
  EXPECT_NEAR(motor_electrical_torque_pu(m, s, v), std::norm(ir) * m.r_r_pu / s, 1e-12);
  EXPECT_DOUBLE_EQ(motor_electrical_torque_pu(m, 0.0, 1.0), 0.0);
}

TEST(InductionMotor, PullOutSlipMaximisesTheTorque) {
  const InductionMotorParams m = table3_motor();
  const double sp = motor_pull_out_slip(m);
  // Thevenin approximation: s_max ≈ R_r / |X_th + X_r| with X_th = X_s·X_m/(X_s + X_m).
  const double xth = 0.295 * 3.5 / (0.295 + 3.5);
  EXPECT_NEAR(sp, 0.02 / (xth + 0.12), 2e-3);
  EXPECT_GT(motor_electrical_torque_pu(m, sp, 1.0), motor_electrical_torque_pu(m, 0.8 * sp, 1.0));
  EXPECT_GT(motor_electrical_torque_pu(m, sp, 1.0), motor_electrical_torque_pu(m, 1.2 * sp, 1.0));
}

TEST(InductionMotor, ThirdOrderConstantsByHand) {
  const InductionMotorParams m = table3_motor();
  // X' = X_s + X_m·X_r/(X_m + X_r) = 0.295 + 0.42/3.62; X_0 = X_s + X_m = 3.795;
  // T'_0 = (X_r + X_m)/(ω0·R_r) = 3.62/(120π·0.02) = 0.480117 s at 60 Hz.
  EXPECT_NEAR(motor_transient_reactance_pu(m), 0.295 + 0.42 / 3.62, 1e-15);
  EXPECT_NEAR(motor_open_circuit_reactance_pu(m), 3.795, 1e-15);
  EXPECT_NEAR(motor_rotor_time_constant_s(m, 60.0), 0.480117, 1e-6);
  // Open stator (E' = V, I = 0) at synchronous speed: E' decays with T'_0 alone.
  const Complex e{0.9, -0.2};
  const Complex rate = motor_third_order_emf_rate(m, 0.0, e, e, 60.0);
  EXPECT_NEAR(std::abs(rate - (-e / 0.480117)), 0.0, 1e-5);
  // At slip s and I = 0 the slip term rotates E' backwards at s·ω0.
  const Complex rate_s = motor_third_order_emf_rate(m, 0.05, e, e, 60.0);
  EXPECT_NEAR(std::abs(rate_s - rate - Complex(0.0, -0.05 * 120.0 * kPi) * e), 0.0, 1e-12);
}

TEST(InductionMotor, ThirdOrderSteadyStateIsTheEquivalentCircuit) {
  const InductionMotorParams m = table3_motor();
  const Complex v = std::polar(0.97, 0.3);
  for (double s : {0.005, 0.0126, 0.05, 0.3, 1.0}) {
    const Complex e = motor_third_order_steady_emf(m, s, v);
    EXPECT_LT(std::abs(motor_third_order_emf_rate(m, s, v, e, 60.0)), 1e-12) << s;
    EXPECT_NEAR(std::abs(motor_third_order_current_pu(m, v, e) - v / motor_impedance_pu(m, s)), 0.0,
                1e-12)
        << s;
    EXPECT_NEAR(motor_third_order_torque_pu(m, v, e), motor_electrical_torque_pu(m, s, 0.97), 1e-12)
        << s;
  }
}

TEST(InductionMotor, MechanicalTorqueLaw) {
  InductionMotorParams m = table3_motor();
  m.torque = {0.2, 0.3, 0.5};
  // T_m = T_0·(a + b·ω + c·ω²) at ω = 0.9.
  EXPECT_NEAR(motor_mechanical_torque_pu(m, 0.8, 0.1), 0.8 * (0.2 + 0.3 * 0.9 + 0.5 * 0.81), 1e-15);
}

TEST(DcLink, EnergyTimeConstantAndPi) {
  GflConverterParams c;
  c.s_mva = 120.0;
  c.refs = {1.0, 0.833, 0.0};
  c.dc_link.enabled = true;
  c.dc_link.c_uf = 100.0;
  c.dc_link.u_dc_kv = 640.0;
  // H_dc = ½·C·U² / S = 0.5·100e-6·(640e3)² / 120e6 = 0.17067 s.
  EXPECT_NEAR(c.dc_link.energy_time_s(c.s_mva), 0.5 * 100e-6 * 640e3 * 640e3 / 120e6, 1e-12);
  // I_cd,ref = I_cd,ref0 + K_p·(u_dc − 1) + x, clamped to [0, I_max].
  EXPECT_NEAR(gfl_d_reference(c, 1.05, 0.01), 0.833 + 2.0 * 0.05 + 0.01, 1e-15);
  EXPECT_DOUBLE_EQ(gfl_d_reference(c, 1.5, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(gfl_d_reference(c, 0.5, 0.0), 0.0);
  c.dc_link.chopper = true;
  EXPECT_NEAR(dc_chopper_power(c.dc_link, 1.15), 20.0 * 0.05, 1e-12);
  EXPECT_DOUBLE_EQ(dc_chopper_power(c.dc_link, 1.05), 0.0);
  c.dc_link.enabled = false;
  EXPECT_DOUBLE_EQ(gfl_d_reference(c, 1.5, 0.0), 0.833);
}

TEST(Metrics, HandMadeSeries) {
  TimeSeries ts;
  ts.columns = {"t_s", "delta_deg", "omega_rad_s", "u_pu", "p_mw", "q_mvar"};
  // Fault 0.1–0.2 s. After clearing: U 1.2 -> 1.0, Q 50 -> −10 (crossing zero at 0.25 s).
  ts.rows = {{0.0, 10, 0, 1.0, 100, 0},    {0.1, 10, 0, 0.3, 10, 80},
             {0.2, -20, 0, 0.3, 10, 80},   {0.22, -20, 0, 1.2, 40, 50},
             {0.24, -15, 0, 1.15, 60, 10}, {0.26, -10, 0, 1.05, 90, -10},
             {0.3, 5, 0.5, 1.0, 100, 0}};
  const auto m = compute_metrics(ts, {0.1, 0.2, 10.0});
  EXPECT_DOUBLE_EQ(m["max_voltage_pu_post"].get<double>(), 1.2);
  EXPECT_DOUBLE_EQ(m["min_voltage_pu_post"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(m["max_q_mvar_post"].get<double>(), 50.0);
  EXPECT_DOUBLE_EQ(m["min_q_mvar_post"].get<double>(), -10.0);
  EXPECT_DOUBLE_EQ(m["min_p_mw_post"].get<double>(), 40.0);
  EXPECT_NEAR(m["q_zero_time_s"].get<double>(), 0.05, 1e-12);  // interpolated at 0.25 s
  EXPECT_NEAR(m["delta_change_on_fault_deg"].get<double>(), -30.0, 1e-12);
  EXPECT_NEAR(m["recovery_time_s"].get<double>(), 0.24 + 0.05 / 0.1 * 0.02 - 0.2,
              1e-12);  // U = 1.1
  EXPECT_EQ(m["synchronism"], "kept");
  EXPECT_TRUE(m["settled"].get<bool>());
  EXPECT_TRUE(m["max_udc_pu"].is_null());
  // A pole slip.
  ts.rows.push_back({0.4, 200, 5, 1.0, 100, 0});
  EXPECT_EQ(compute_metrics(ts, {0.1, 0.2, 10.0})["synchronism"], "lost");
}

TEST(Metrics, AMeterWindowDelaysTheExtremesButNotTheCrossings) {
  TimeSeries ts;
  ts.columns = {"t_s", "delta_deg", "omega_rad_s", "u_pu", "p_mw", "q_mvar"};
  // A one-window meter reads the fault (U 0.3) until 0.21 s after the 0.2 s clearing.
  ts.rows = {{0.0, 0, 0, 1.0, 100, 0},  {0.2, 0, 0, 0.3, 10, 80},   {0.205, 0, 0, 0.5, 20, 70},
             {0.21, 0, 0, 1.2, 40, 50}, {0.24, 0, 0, 1.05, 60, 10}, {0.26, 0, 0, 1.0, 90, -10}};
  MetricContext mc{0.1, 0.2, 0.0};
  mc.meter_window_s = 0.01;
  const auto m = compute_metrics(ts, mc);
  EXPECT_DOUBLE_EQ(m["min_voltage_pu_post"].get<double>(), 1.0);  // not the meter's 0.3 / 0.5
  EXPECT_DOUBLE_EQ(m["max_q_mvar_post"].get<double>(), 50.0);
  EXPECT_DOUBLE_EQ(m["min_p_mw_post"].get<double>(), 40.0);
  EXPECT_DOUBLE_EQ(m["max_voltage_pu_post"].get<double>(), 1.2);
  EXPECT_NEAR(m["q_zero_time_s"].get<double>(), 0.05, 1e-12);  // still from clearing
  // Recovery from clearing: U leaves [0.9, 1.1] last at 0.21 s (1.2), back at 1.1 by 0.23 s.
  EXPECT_NEAR(m["recovery_time_s"].get<double>(), 0.21 + 0.1 / 0.15 * 0.03 - 0.2, 1e-12);
}

}  // namespace
}  // namespace ibrsim
