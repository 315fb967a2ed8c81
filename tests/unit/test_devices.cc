#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "analysis/metrics.h"
#include "core/error.h"
#include "devices/gfl_converter/gfl_control.h"
#include "devices/gfl_converter/gfl_converter.h"
#include "devices/induction_motor/induction_motor.h"
#include "devices/induction_motor/induction_motor_model.h"
#include "network/emt_circuit.h"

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

// The DC-voltage loop's margins by hand. With K_i = 0 and no current lag or delay,
// L(s) = K_p / (2·H_dc·s): crossover ω_c = K_p / (2·H_dc), phase −90°, so the phase margin is
// 90° and the delay margin (π/2)/ω_c = π·H_dc/K_p. A transport delay T_d takes ω_c·T_d off the
// phase margin and T_d off the delay margin; the crossover does not move.
TEST(DcLink, PhaseAndDelayMarginsOfTheVoltageLoop) {
  GflConverterParams c;
  c.s_mva = 120.0;
  c.dc_link.enabled = true;
  c.dc_link.c_uf = 100.0;
  c.dc_link.u_dc_kv = 640.0;
  c.dc_link.kp = 2.0;
  c.dc_link.ki = 0.0;
  c.dynamics.current_tau_s = 0.0;
  c.dynamics.delay_s = 0.0;
  const double h = c.dc_link.energy_time_s(c.s_mva), wc = 2.0 / (2.0 * h);
  EXPECT_NEAR(dc_loop_phase_margin_deg(c), 90.0, 1e-6);
  EXPECT_NEAR(dc_loop_delay_margin_s(c), kPi * h / 2.0, 1e-9);
  c.dynamics.delay_s = 0.1;
  EXPECT_NEAR(dc_loop_phase_margin_deg(c), 90.0 - rad_to_deg(wc * 0.1), 1e-6);
  EXPECT_NEAR(dc_loop_delay_margin_s(c), kPi * h / 2.0 - 0.1, 1e-9);
  c.dynamics.delay_s = kPi * h;  // beyond the margin: none left
  EXPECT_LT(dc_loop_phase_margin_deg(c), 0.0);
  EXPECT_DOUBLE_EQ(dc_loop_delay_margin_s(c), 0.0);
  c.dc_link.kp = 0.0;  // no loop
  EXPECT_TRUE(std::isinf(dc_loop_delay_margin_s(c)));
}

// The converter device's guards (devices/gfl_converter/gfl_converter.h): which are declared for
// each strategy, their values by hand, and their actions.
GflConverterParams guard_converter(LvrtStrategy st) {
  GflConverterParams c;
  c.name = "gfl";
  c.s_mva = 100.0;
  c.refs = {1.0, 0.8, 0.0};
  c.lvrt.strategy = st;
  c.dynamics = {0.002, 0.007, 0.0};  // filtered measurement
  return c;
}
int guard_index(const Device& d, const std::string& name) {
  for (std::size_t k = 0; k < d.guards().size(); ++k)
    if (d.guards()[k].name == name) return static_cast<int>(k);
  return -1;
}

TEST(GflConverterGuards, DeclaredPerStrategy) {
  const SystemBase base{100.0, 230.0, 60.0};
  const GflConverter trad(guard_converter(LvrtStrategy::kTraditional), base);
  EXPECT_GE(guard_index(trad, "lvrt_entry"), 0);
  EXPECT_LT(guard_index(trad, "release_above"), 0);
  EXPECT_LT(guard_index(trad, "decoupled_due"), 0);
  const GflConverter dec(guard_converter(LvrtStrategy::kDecoupled), base);
  for (const char* g : {"lvrt_entry", "lvrt_recovered", "decoupled_due", "release_above",
                        "release_below", "q_saturation", "d_limit"})
    EXPECT_GE(guard_index(dec, g), 0) << g;
  EXPECT_EQ(dec.guards()[guard_index(dec, "release_above")].direction, GuardDirection::kFalling);
  EXPECT_EQ(dec.guards()[guard_index(dec, "release_below")].direction, GuardDirection::kRising);
  EXPECT_TRUE(dec.guards()[guard_index(dec, "q_saturation")].kink);
  auto hold = guard_converter(LvrtStrategy::kTraditional);
  hold.lvrt.exit_hold_s = 0.05;
  const GflConverter h(hold, base);
  EXPECT_GE(guard_index(h, "lvrt_hold_expired"), 0);
  EXPECT_GE(guard_index(h, "lvrt_sag_during_hold"), 0);
  const GflConverter none(guard_converter(LvrtStrategy::kNone), base);
  EXPECT_TRUE(none.guards().empty());
}

TEST(GflConverterGuards, ValuesByHandAndActions) {
  const SystemBase base{100.0, 230.0, 60.0};
  GflConverter c(guard_converter(LvrtStrategy::kDecoupled), base);
  const double x0[1] = {0.0};
  c.set_operating_point({1.0, 0.0}, x0);
  std::vector<double> y(c.rms_size()), g(c.guards().size());
  c.rms_initial(y.data());
  const int entry = guard_index(c, "lvrt_entry"), due = guard_index(c, "decoupled_due"),
            above = guard_index(c, "release_above"), below = guard_index(c, "release_below");
  // Aligned at 1 pu: entry = U_m − U_low = 0.1; the others unarmed (1).
  c.rms_guards(0.0, {1.0, 0.0}, y.data(), g.data());
  EXPECT_NEAR(g[entry], 0.1, 1e-12);
  EXPECT_EQ(g[due], 1.0);
  EXPECT_EQ(g[above], 1.0);
  // The measured voltage at 0.5 pu: entry negative; firing it enters LVRT and arms the timer.
  y[GflConverter::kUdMeas] = 0.5;
  c.rms_guards(0.2, {1.0, 0.0}, y.data(), g.data());
  EXPECT_NEAR(g[entry], 0.5 - 0.9, 1e-12);
  EXPECT_EQ(c.fire(entry, -1, 0.2), "LVRT entry");
  EXPECT_TRUE(c.logic().mode.lvrt_active);
  c.rms_guards(0.25, {1.0, 0.0}, y.data(), g.data());
  EXPECT_EQ(g[entry], 1.0);
  EXPECT_NEAR(g[due], 0.25 - (0.2 + 0.1), 1e-12);  // t − (entry + t_act)
  EXPECT_EQ(c.fire(due, +1, 0.3), "decoupled compensation on");
  // LVRT exits (by the level check) with the measured θ_v at +5°: the release guards armed,
  // θ_v − 1° and θ_v + 1°.
  const double th = deg_to_rad(5.0);
  y[GflConverter::kUdMeas] = std::cos(th);
  y[GflConverter::kUqMeas] = std::sin(th);
  EXPECT_EQ(c.rms_settle(0.4, {1.0, 0.0}, y.data()), "LVRT exit");
  c.rms_guards(0.4, {1.0, 0.0}, y.data(), g.data());
  EXPECT_NEAR(g[above], th - deg_to_rad(1.0), 1e-12);
  EXPECT_NEAR(g[below], th + deg_to_rad(1.0), 1e-12);
  // θ_v swept to −5° within a step: only `release_above` crossed in its direction (falling);
  // it starts the release hold (0.02 s), which disarms the entry guards and arms its own:
  // leaving the band (θ_v − 1° rising, θ_v + 1° falling) and the timer t − (t_in + hold).
  const int left_above = guard_index(c, "release_band_left_above"),
            left_below = guard_index(c, "release_band_left_below"),
            expired = guard_index(c, "release_hold_expired");
  EXPECT_EQ(c.fire(above, -1, 0.41), "PLL error inside the release band, release hold started");
  EXPECT_TRUE(c.logic().mode.decoupled_active);
  const double th2 = deg_to_rad(-5.0);
  y[GflConverter::kUdMeas] = std::cos(th2);
  y[GflConverter::kUqMeas] = std::sin(th2);
  c.rms_guards(0.415, {1.0, 0.0}, y.data(), g.data());
  EXPECT_EQ(g[above], 1.0);
  EXPECT_EQ(g[below], 1.0);
  EXPECT_NEAR(g[left_above], th2 - deg_to_rad(1.0), 1e-12);
  EXPECT_NEAR(g[left_below], th2 + deg_to_rad(1.0), 1e-12);
  EXPECT_NEAR(g[expired], 0.415 - (0.41 + 0.02), 1e-12);
  // Out through the lower edge: the hold stops and the entry guards are armed again.
  EXPECT_EQ(c.fire(left_below, -1, 0.412),
            "PLL error left the release band during the release hold");
  c.rms_guards(0.415, {1.0, 0.0}, y.data(), g.data());
  EXPECT_NEAR(g[below], th2 + deg_to_rad(1.0), 1e-12);
  EXPECT_EQ(g[expired], 1.0);
  // In again, and the hold runs out: released.
  EXPECT_EQ(c.fire(below, +1, 0.45), "PLL error inside the release band, release hold started");
  EXPECT_EQ(c.fire(expired, +1, 0.47), "decoupled compensation released");
  EXPECT_FALSE(c.logic().mode.decoupled_active);
  // Armed already inside the band: the level check starts the hold at once, and releases when
  // it has run.
  c.logic().mode = {true, true};
  y[GflConverter::kUdMeas] = 1.0;
  y[GflConverter::kUqMeas] = 0.0;
  EXPECT_EQ(c.rms_settle(0.5, {1.0, 0.0}, y.data()), "LVRT exit");
  EXPECT_EQ(c.rms_settle(0.52, {1.0, 0.0}, y.data()), "decoupled compensation released");
}

TEST(GflConverterEmt, ANonFiniteOrDivergedStateIsReported) {
  const SystemBase base{100.0, 230.0, 60.0};
  GflConverter c(guard_converter(LvrtStrategy::kTraditional), base);
  const double x0[1] = {0.0};
  c.set_operating_point({1.0, 0.0}, x0);
  EmtCircuit circuit(3);
  for (int k = 0; k < 3; ++k) circuit.add_resistor(k, -1, 1.0);
  EmtAttachment a;
  a.circuit = &circuit;
  for (int k = 0; k < 3; ++k) a.node[k] = k;
  a.omega0_rad_s = base.omega0_rad_s();
  a.step_s = 20e-6;
  a.s_base_mva = 100.0;
  c.emt_attach(a);
  circuit.initialize(0.0, {1.0, -0.5, -0.5});
  c.emt_measure(0.0);
  EXPECT_EQ(c.emt_check(), "");
  circuit.initialize(0.0, {500.0, -250.0, -250.0});  // 500 pu: diverged, but finite
  c.emt_measure(20e-6);
  EXPECT_NE(c.emt_check().find("|U_c| = 500 pu"), std::string::npos) << c.emt_check();
  circuit.initialize(0.0, {std::nan(""), 0.0, 0.0});
  c.emt_measure(20e-6);
  EXPECT_NE(c.emt_check().find("= nan"), std::string::npos) << c.emt_check();
}

TEST(InductionMotorDevice, SteadyStateDrawsItsPowerAndHoldsTheTorque) {
  InductionMotorParams m = table3_motor();
  m.name = "im";
  m.p_mw = 200.0;
  const SystemBase base{100.0, 230.0, 60.0};
  InductionMotor d(m, base);
  const Complex v{0.98, 0.1};
  // The slip at which the motor draws 200 MW (bisection on the steady equation).
  double lo = 1e-6, hi = motor_pull_out_slip(m), r = 0.0;
  for (int i = 0; i < 100; ++i) {
    const double x[1] = {0.5 * (lo + hi)};
    d.steady_equations(v, x, &r);
    (r > 0.0 ? hi : lo) = x[0];
  }
  const double x[1] = {0.5 * (lo + hi)};
  const Complex inj = d.steady_equations(v, x, &r);
  EXPECT_NEAR((-v * std::conj(inj)).real() * 100.0, 200.0, 1e-6);  // drawn, MW
  d.set_operating_point(v, x);
  std::vector<double> y(d.rms_size()), yp(d.rms_size(), 0.0), res(d.rms_size());
  d.rms_initial(y.data());
  d.rms_residual(0.0, v, y.data(), yp.data(), res.data());
  EXPECT_NEAR(res[0], 0.0, 1e-12);  // T_m = T_e at the operating point
  // Beyond pull-out: no stable steady state.
  const double beyond[1] = {1.2 * motor_pull_out_slip(m)};
  EXPECT_THROW(d.set_operating_point(v, beyond), NumericalError);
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
