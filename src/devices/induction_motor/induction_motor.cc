#include "devices/induction_motor/induction_motor.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/error.h"
#include "network/emt_circuit.h"
#include "network/three_phase.h"

namespace ibrsim {

namespace {
// The EMT terminal resistor (pu, system base), compensated by the injection (as the ideal
// converter's, devices/gfl_converter/gfl_converter_emt.cc).
constexpr double kDampingR = 20.0;
}  // namespace

InductionMotor::InductionMotor(const InductionMotorParams& p, const SystemBase& base)
    : Device(p.name, p.bus), p_(p), base_(base), k_(p.s_mva / base.s_base_mva) {
  vars_ = {{"slip", "pu", true}};
  if (p_.model == MotorModel::kThirdOrder) {
    vars_.push_back({"e_prime_re", "pu", true});
    vars_.push_back({"e_prime_im", "pu", true});
  }
  channels_ = {{"slip", "pu"},
               {"speed_pu", "pu"},
               {"torque_pu", "pu"},
               {"p_mw", "MW", true},
               {"q_mvar", "MVAr", true}};
  guards_ = {{"stall", GuardDirection::kEither, true}};
}

// ---- Steady state ---------------------------------------------------------------------------

bool InductionMotor::steady_guess(const Thevenin& /*alone*/, double* x, Complex* /*v*/) const {
  x[0] = 0.01;
  return false;
}

Complex InductionMotor::steady_equations(Complex v, const double* x, double* r) const {
  const Complex y = motor_admittance_system_pu(p_, x[0], base_.s_base_mva);
  r[0] = std::norm(v) * y.real() - p_.p_mw / base_.s_base_mva;
  return -v * y;
}

void InductionMotor::steady_limit(double* x) const {
  x[0] = std::clamp(x[0], 1e-9, 1.0);  // keep the slip in (0, 1]
}

void InductionMotor::set_operating_point(Complex v, const double* x) {
  const double slip = x[0];
  if (slip >= motor_pull_out_slip(p_))
    throw NumericalError(0.0,
                         fmt::format("motor '{}' slip {:.4f} beyond pull-out {:.4f}", name(), slip,
                                     motor_pull_out_slip(p_)),
                         "no stable pre-fault steady state for the motor: its load exceeds what "
                         "the network voltage can carry",
                         NumericalError::Kind::kNoSolution);
  v0_ = v;
  slip0_ = slip;
  t0_ =
      motor_electrical_torque_pu(p_, slip, std::abs(v)) / motor_mechanical_torque_pu(p_, 1.0, slip);
}

Complex InductionMotor::operating_injection() const {
  return -v0_ * motor_admittance_system_pu(p_, slip0_, base_.s_base_mva);
}

Complex InductionMotor::rms_negative_sequence_admittance() const {
  return motor_admittance_system_pu(p_, 2.0 - slip0_, base_.s_base_mva);
}

double InductionMotor::net_torque(double slip, double t_e) const {
  // 2H·ds/dt = T_m − T_e. A stalled rotor (s >= 1) is held by the load: the load torque is
  // reactive at standstill and cannot drive the rotor backwards.
  const double net = motor_mechanical_torque_pu(p_, t0_, slip) - t_e;
  return slip >= 1.0 ? std::min(net, 0.0) : net;
}

// ---- Phasor face ----------------------------------------------------------------------------

void InductionMotor::rms_initial(double* y) const {
  y[kSlip] = slip0_;
  if (p_.model == MotorModel::kThirdOrder) {
    const Complex e = motor_third_order_steady_emf(p_, slip0_, v0_);
    y[kEmfRe] = e.real();
    y[kEmfIm] = e.imag();
  }
}

InductionMotor::Phasor InductionMotor::rms_phasor(Complex v, const double* y) const {
  Phasor ph;
  if (p_.model == MotorModel::kThirdOrder) {
    const Complex e(y[kEmfRe], y[kEmfIm]);
    ph.i = motor_third_order_current_pu(p_, v, e);
    ph.t_e = motor_third_order_torque_pu(p_, v, e);
  } else {
    ph.i = v / motor_impedance_pu(p_, y[kSlip]);
    ph.t_e = motor_electrical_torque_pu(p_, y[kSlip], std::abs(v));
  }
  return ph;
}

Complex InductionMotor::rms_residual(double /*t*/, Complex v, const double* y, const double* yp,
                                     double* r) const {
  const double slip = y[kSlip];
  Complex inj;
  double t_e = 0.0;
  if (p_.model == MotorModel::kThirdOrder) {
    const Complex e(y[kEmfRe], y[kEmfIm]);
    inj = -k_ * motor_third_order_current_pu(p_, v, e);
    t_e = motor_third_order_torque_pu(p_, v, e);
    const Complex de = motor_third_order_emf_rate(p_, slip, v, e, base_.f_hz);
    r[kEmfRe] = yp[kEmfRe] - de.real();
    r[kEmfIm] = yp[kEmfIm] - de.imag();
  } else {
    inj = -v * motor_admittance_system_pu(p_, slip, base_.s_base_mva);
    t_e = motor_electrical_torque_pu(p_, slip, std::abs(v));
  }
  r[kSlip] = 2.0 * p_.h_s * yp[kSlip] - net_torque(slip, t_e);
  return inj;
}

RmsPattern InductionMotor::rms_pattern() const {
  RmsPattern pat;
  const int n = rms_size();
  for (int row = 0; row < n; ++row) {
    pat.entries.emplace_back(row, kBusVoltageRe);
    pat.entries.emplace_back(row, kBusVoltageIm);
    for (int k = 0; k < n; ++k) pat.entries.emplace_back(row, k);
  }
  for (int k = 0; k < n; ++k) pat.injection.push_back(k);
  return pat;
}

void InductionMotor::rms_guards(double /*t*/, Complex /*v*/, const double* y, double* g) const {
  g[0] = y[kSlip] - 1.0;
}

void InductionMotor::outputs(double slip, double t_e, Complex s_drawn, double* out) const {
  out[kChSlip] = slip;
  out[kChSpeed] = 1.0 - slip;
  out[kChTorque] = t_e;
  out[kChP] = s_drawn.real() * base_.s_base_mva;
  out[kChQ] = s_drawn.imag() * base_.s_base_mva;
}

void InductionMotor::rms_outputs(double /*t*/, Complex v, const double* y, double* out) const {
  const Phasor ph = rms_phasor(v, y);
  outputs(y[kSlip], ph.t_e, k_ * v * std::conj(ph.i), out);
}

std::string InductionMotor::rms_describe(Complex v, const double* y) const {
  return fmt::format("motor {}: slip = {:.4f}, |V| = {:.4f} pu", name(), y[kSlip], std::abs(v));
}

std::string InductionMotor::fire(int /*k*/, int direction, double /*t*/) {
  return direction > 0 ? "rotor stalled" : "rotor turning again";
}

// ---- EMT face: the fifth-order model --------------------------------------------------------
// Stationary frame, motor base: dψ_s/dt = v_s − R_s·i_s, dψ_r/dt = −R_r·i_r + j·ω_r·ψ_r,
// ψ_s = L_ss·i_s + L_m·i_r, ψ_r = L_m·i_s + L_rr·i_r (L = X/ω0, L_ss = (X_s + X_m)/ω0,
// L_rr = (X_r + X_m)/ω0), T_e = ω0·Im(conj(ψ_s)·i_s) (the air-gap power), 2H·ds/dt = T_m − T_e,
// ω_r = ω0·(1 − s).

// The motor is injected explicitly (its current from the previous step's state) with the
// compensated terminal resistor R_d: the discrete loop through the transient inductance
// L' = X'/(ω0·S_m/S_b) is stable only for h < 4·L'/R_d (measured within 1 % of the prediction
// on five variants); required with a 20 % margin. And ten steps per the inertia constant.
std::vector<EmtStepLimit> InductionMotor::emt_step_limits(const EmtAttachment& a) const {
  const double l_sys = motor_transient_reactance_pu(p_) / (a.omega0_rad_s * k_);
  return {{0.8 * 4.0 * l_sys / kDampingR,
           fmt::format("its explicit injection through the transient reactance X' = {:.3g} pu",
                       motor_transient_reactance_pu(p_))},
          {p_.h_s / 10.0, fmt::format("its inertia h_s = {:.3g} s", p_.h_s)}};
}

void InductionMotor::currents(const Flux& x, Complex& is, Complex& ir) const {
  const Emt& e = emt_;
  is = (e.lrr * x.psi_s - e.lm * x.psi_r) / e.det;
  ir = (e.lss * x.psi_r - e.lm * x.psi_s) / e.det;
}

void InductionMotor::emt_attach(const EmtAttachment& a) {
  Emt& e = emt_;
  e = Emt{};
  e.circuit = a.circuit;
  for (int ph = 0; ph < 3; ++ph) e.node[ph] = a.node[ph];
  e.w0 = a.omega0_rad_s;
  e.h = a.step_s;
  e.w0h = unit_phasor(e.w0 * e.h);
  for (int ph = 0; ph < 3; ++ph) {
    const int el = a.circuit->add_resistor(e.node[ph], -1, kDampingR);
    a.circuit->set_initial_current(el, phase_value(v0_ / kDampingR, 0.0, ph));
  }
  e.lm = p_.x_m_pu / e.w0;
  e.lss = (p_.z_s_pu.imag() + p_.x_m_pu) / e.w0;
  e.lrr = (p_.x_r_pu + p_.x_m_pu) / e.w0;
  e.det = e.lss * e.lrr - e.lm * e.lm;
  // Steady state at slip s0: I_s = V/Z_m, E = V − Z_s·I_s, I_r = −E/(R_r/s + jX_r).
  const Complex is = v0_ / motor_impedance_pu(p_, slip0_);
  const Complex emf = v0_ - p_.z_s_pu * is, ir = -emf / Complex(p_.r_r_pu / slip0_, p_.x_r_pu);
  e.x.psi_s = e.lss * is + e.lm * ir;
  e.x.psi_r = e.lm * is + e.lrr * ir;
  e.x.slip = slip0_;
  e.vs = v0_;
}

void InductionMotor::emt_before_step(double t_next) {
  Emt& e = emt_;
  EmtCircuit& c = *e.circuit;
  Complex is, ir;
  currents(e.x, is, ir);
  // The states are at the circuit's time; the space vector turns at ω0 until t_next.
  double i_abc[3];
  const double dt = t_next - c.t();
  phase_values_rot(is, std::fabs(dt - e.h) <= 1e-9 * e.h ? e.w0h : unit_phasor(e.w0 * dt), i_abc);
  for (int ph = 0; ph < 3; ++ph)
    c.add_injection(e.node[ph], -k_ * i_abc[ph] + c.voltage(e.node[ph]) / kDampingR);
}

void InductionMotor::emt_measure(double /*dt*/) {
  Emt& e = emt_;
  double vabc[3];
  for (int ph = 0; ph < 3; ++ph) vabc[ph] = e.circuit->voltage(e.node[ph]);
  e.vs = park(vabc, 0.0);  // the stationary-frame space vector
}

void InductionMotor::emt_advance(double dt) {
  if (dt <= 0.0) return;
  Emt& e = emt_;
  // The voltage space vector, sampled at the end of the step (the circuit is at t + dt), turns
  // at ω0 over it (the stationary frame): held still it would lead by half a step, ω0·h/2, and
  // shift the motor's P by about Q·ω0·h/2 (0.3 % in Case 3 at 20 µs).
  const Complex back = unit_phasor(-0.5 * e.w0 * dt);
  const Complex v1 = e.vs, v_half = v1 * back, v0 = v_half * back;
  auto f = [&](const Flux& y, Complex vs, Complex& dps, Complex& dpr, double& ds) {
    Complex is, ir;
    currents(y, is, ir);
    dps = vs - p_.z_s_pu.real() * is;
    dpr = -p_.r_r_pu * ir + Complex(0.0, e.w0 * (1.0 - y.slip)) * y.psi_r;
    const double te = e.w0 * std::imag(std::conj(y.psi_s) * is);
    ds = net_torque(y.slip, te) / (2.0 * p_.h_s);
  };
  // RK4 over dt.
  const Flux& x = e.x;
  Complex a1, b1, a2, b2, a3, b3, a4, b4;
  double c1, c2, c3, c4;
  f(x, v0, a1, b1, c1);
  Flux k = x;
  k.psi_s += 0.5 * dt * a1;
  k.psi_r += 0.5 * dt * b1;
  k.slip += 0.5 * dt * c1;
  f(k, v_half, a2, b2, c2);
  k = x;
  k.psi_s += 0.5 * dt * a2;
  k.psi_r += 0.5 * dt * b2;
  k.slip += 0.5 * dt * c2;
  f(k, v_half, a3, b3, c3);
  k = x;
  k.psi_s += dt * a3;
  k.psi_r += dt * b3;
  k.slip += dt * c3;
  f(k, v1, a4, b4, c4);
  e.x.psi_s += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  e.x.psi_r += dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
  e.x.slip += dt / 6.0 * (c1 + 2.0 * c2 + 2.0 * c3 + c4);
}

void InductionMotor::emt_guards(double /*t*/, double* g) const {
  g[0] = emt_.x.slip - 1.0;
}

void InductionMotor::emt_outputs(double /*t*/, double* out, bool /*metered_only*/) const {
  const Emt& e = emt_;
  Complex is, ir;
  currents(e.x, is, ir);
  const double te = e.w0 * std::imag(std::conj(e.x.psi_s) * is);
  outputs(e.x.slip, te, k_ * e.vs * std::conj(is), out);
}

bool InductionMotor::emt_bus_currents(double i_abc[3]) const {
  Complex is, ir;
  currents(emt_.x, is, ir);
  phase_values(-k_ * is, 0.0, i_abc);
  return true;
}

std::string InductionMotor::emt_check() const {
  const Flux& x = emt_.x;
  for (const auto& [what, v] :
       {std::pair{"psi_s,re", x.psi_s.real()}, std::pair{"psi_s,im", x.psi_s.imag()},
        std::pair{"psi_r,re", x.psi_r.real()}, std::pair{"psi_r,im", x.psi_r.imag()},
        std::pair{"slip", x.slip}})
    if (!std::isfinite(v)) return fmt::format("motor {}: {} = {}", name(), what, v);
  // A flux a hundred times its rated value, or a rotor ten times synchronous speed: diverged.
  const double psi_rated = 1.0 / emt_.w0;
  if (std::abs(x.psi_s) > 100.0 * psi_rated || std::abs(x.psi_r) > 100.0 * psi_rated)
    return fmt::format("motor {}: flux {:.4g} pu·s (rated {:.4g})", name(),
                       std::max(std::abs(x.psi_s), std::abs(x.psi_r)), psi_rated);
  if (std::fabs(x.slip) > 10.0) return fmt::format("motor {}: slip = {:.4g}", name(), x.slip);
  return "";
}

std::string InductionMotor::emt_describe() const {
  return fmt::format("motor {}: slip = {:.4f}, |V| = {:.4f} pu", name(), emt_.x.slip,
                     std::abs(emt_.vs));
}

}  // namespace ibrsim
