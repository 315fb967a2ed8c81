#include "devices/sync_machine/sync_machine.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>

#include <fmt/format.h>

#include "core/error.h"
#include "network/emt_circuit.h"
#include "network/three_phase.h"

namespace ibrsim {

namespace {

constexpr std::size_t kMaxVariables = 13;  // δ, ω, four fluxes, three exciter, two governor

// a + c·b, field by field.
MachineState axpy(const MachineState& a, double c, const MachineState& b) {
  MachineState r;
  r.delta = a.delta + c * b.delta;
  r.omega = a.omega + c * b.omega;
  r.eq1 = a.eq1 + c * b.eq1;
  r.ed1 = a.ed1 + c * b.ed1;
  r.psi1d = a.psi1d + c * b.psi1d;
  r.psi2q = a.psi2q + c * b.psi2q;
  return r;
}

}  // namespace

SyncMachine::SyncMachine(const MachineUnitParams& p, const SystemBase& base)
    : Device(p.name, p.bus), p_(p), base_(base), k_(p.s_mva / base.s_base_mva) {
  vars_ = {{"delta", "rad", true}, {"omega", "pu", true}};
  auto add = [&](int& index, const char* name) {
    index = static_cast<int>(vars_.size());
    vars_.push_back({name, "pu", true});
  };
  if (p_.machine.model != MachineModel::kClassical) {
    add(i_eq1_, "e1_q");
    add(i_ed1_, "e1_d");
  }
  if (p_.machine.model == MachineModel::kSubtransient) {
    add(i_psi1d_, "psi_1d");
    add(i_psi2q_, "psi_2q");
  }
  if (p_.has_exciter) {
    add(i_vr_, "v_r");
    add(i_efd_, "e_fd");
    add(i_rf_, "r_f");
    guards_.push_back({"v_r_max", GuardDirection::kEither, true});
    guards_.push_back({"v_r_min", GuardDirection::kEither, true});
  }
  if (p_.has_governor) {
    add(i_x1_, "valve");
    add(i_x2_, "turbine");
    guards_.push_back({"valve_max", GuardDirection::kEither, true});
    guards_.push_back({"valve_min", GuardDirection::kEither, true});
  }
  channels_ = {{"delta_deg", "deg"},     {"speed_pu", "pu"},   {"p_mw", "MW", true},
               {"q_mvar", "MVAr", true}, {"u_pu", "pu", true}, {"efd_pu", "pu"},
               {"te_pu", "pu"},          {"tm_pu", "pu"}};
}

// ---- Steady state: the current delivered, from the dispatch -----------------------------------

bool SyncMachine::steady_guess(const Thevenin& alone, double* x, Complex* v_guess) const {
  const MachineDispatch& d = p_.dispatch;
  Complex v, s;
  if (std::abs(d.v_start) > 0.0) {
    v = d.v_start;
    s = d.s_start_mva / base_.s_base_mva;
  } else {
    const double angle = d.slack ? deg_to_rad(d.angle_deg)
                                 : (std::abs(alone.u_pu) > 0.0 ? std::arg(alone.u_pu) : 0.0);
    v = std::polar(d.v_pu, angle);
    s = d.p_mw / base_.s_base_mva;
  }
  const Complex i = std::conj(s / v);
  x[0] = i.real();
  x[1] = i.imag();
  *v_guess = v;
  return true;
}

Complex SyncMachine::steady_equations(Complex v, const double* x, double* r) const {
  const MachineDispatch& d = p_.dispatch;
  const Complex i(x[0], x[1]);
  r[0] = d.slack ? std::imag(v * std::polar(1.0, -deg_to_rad(d.angle_deg)))
                 : std::real(v * std::conj(i)) - d.p_mw / base_.s_base_mva;
  r[1] = std::abs(v) - d.v_pu;
  return i;
}

void SyncMachine::set_operating_point(Complex v, const double* x) {
  v0_ = v;
  i0_ = Complex(x[0], x[1]);
  const Complex s = v * std::conj(i0_) / k_;  // machine pu
  init_ = initialize_machine(p_.machine, v, s);
  s0_ = State{};
  s0_.m = init_.x;
  try {
    if (p_.has_exciter) {
      const Dc1aInit e = initialize_dc1a(p_.exciter, init_.e_fd, std::abs(v));
      s0_.e = e.x;
      v_ref_ = e.v_ref;
    }
    if (p_.has_governor) s0_.g = initialize_tgov1(p_.governor, init_.t_m);
  } catch (const NumericalError& e) {
    throw NumericalError(0.0, fmt::format("machine {}: {}", name(), e.state()),
                         fmt::format("machine '{}' at P = {:.2f} MW, Q = {:.2f} MVAr: {}", name(),
                                     s.real() * p_.s_mva, s.imag() * p_.s_mva, e.what()),
                         NumericalError::Kind::kNoSolution);
  }
}

// ---- States and rates -------------------------------------------------------------------------

SyncMachine::State SyncMachine::unpack(const double* y) const {
  State s;
  s.m.delta = y[0];
  s.m.omega = y[1];
  s.m.eq1 = i_eq1_ >= 0 ? y[i_eq1_] : init_.x.eq1;
  s.m.ed1 = i_ed1_ >= 0 ? y[i_ed1_] : init_.x.ed1;
  if (i_psi1d_ >= 0) {
    s.m.psi1d = y[i_psi1d_];
    s.m.psi2q = y[i_psi2q_];
  }
  if (i_vr_ >= 0) s.e = {y[i_vr_], y[i_efd_], y[i_rf_]};
  if (i_x1_ >= 0) s.g = {y[i_x1_], y[i_x2_]};
  return s;
}

void SyncMachine::pack(const State& s, double* y) const {
  y[0] = s.m.delta;
  y[1] = s.m.omega;
  if (i_eq1_ >= 0) {
    y[i_eq1_] = s.m.eq1;
    y[i_ed1_] = s.m.ed1;
  }
  if (i_psi1d_ >= 0) {
    y[i_psi1d_] = s.m.psi1d;
    y[i_psi2q_] = s.m.psi2q;
  }
  if (i_vr_ >= 0) {
    y[i_vr_] = s.e.v_r;
    y[i_efd_] = s.e.e_fd;
    y[i_rf_] = s.e.r_f;
  }
  if (i_x1_ >= 0) {
    y[i_x1_] = s.g.x1;
    y[i_x2_] = s.g.x2;
  }
}

SyncMachine::State SyncMachine::rates(const State& s, const StatorSolution& st, double v_t) const {
  State d;
  d.m = machine_rates(p_.machine, base_.omega0_rad_s(), s.m, st, field_voltage(s), mech_torque(s));
  if (p_.has_exciter) d.e = dc1a_rates(p_.exciter, s.e, v_t, v_ref_);
  if (p_.has_governor) d.g = tgov1_rates(p_.governor, s.g, s.m.omega, init_.t_m);
  return d;
}

void SyncMachine::guard_values(const State& s, double* g) const {
  int k = 0;
  if (p_.has_exciter) {
    g[k++] = s.e.v_r - p_.exciter.v_rmax_pu;
    g[k++] = s.e.v_r - p_.exciter.v_rmin_pu;
  }
  if (p_.has_governor) {
    g[k++] = s.g.x1 - p_.governor.v_max_pu;
    g[k++] = s.g.x1 - p_.governor.v_min_pu;
  }
}

void SyncMachine::outputs(const State& s, const StatorSolution& st, Complex v, double* out) const {
  const Complex s_out = v * std::conj(st.i) * p_.s_mva;  // MVA delivered
  out[kChDelta] = rad_to_deg(s.m.delta);
  out[kChSpeed] = s.m.omega;
  out[kChP] = s_out.real();
  out[kChQ] = s_out.imag();
  out[kChU] = std::abs(v);
  out[kChEfd] = field_voltage(s);
  out[kChTe] = st.t_e;
  out[kChTm] = mech_torque(s);
}

std::string SyncMachine::describe(const State& s, Complex v) const {
  return fmt::format(
      "machine {}: delta = {:.2f} deg, speed = {:.5f} pu, |V| = {:.4f} pu, E_fd = "
      "{:.4f} pu",
      name(), rad_to_deg(s.m.delta), s.m.omega, std::abs(v), field_voltage(s));
}

// ---- Phasor face ------------------------------------------------------------------------------

void SyncMachine::rms_initial(double* y) const {
  pack(s0_, y);
}

Complex SyncMachine::rms_residual(double /*t*/, Complex v, const double* y, const double* yp,
                                  double* r) const {
  const State s = unpack(y);
  const StatorSolution st = solve_stator(p_.machine, s.m, v);
  const State d = rates(s, st, std::abs(v));
  std::array<double, kMaxVariables> rate;
  pack(d, rate.data());
  for (std::size_t k = 0; k < vars_.size(); ++k) r[k] = yp[k] - rate[k];
  return k_ * st.i;
}

RmsPattern SyncMachine::rms_pattern() const {
  RmsPattern pat;
  const int n = rms_size();
  for (int row = 0; row < n; ++row) {
    pat.entries.emplace_back(row, kBusVoltageRe);
    pat.entries.emplace_back(row, kBusVoltageIm);
    for (int k = 0; k < n; ++k) pat.entries.emplace_back(row, k);
  }
  pat.injection.push_back(0);
  for (int k : {i_eq1_, i_ed1_, i_psi1d_, i_psi2q_})
    if (k >= 0) pat.injection.push_back(k);
  return pat;
}

void SyncMachine::rms_guards(double /*t*/, Complex /*v*/, const double* y, double* g) const {
  guard_values(unpack(y), g);
}

void SyncMachine::rms_outputs(double /*t*/, Complex v, const double* y, double* out) const {
  const State s = unpack(y);
  outputs(s, solve_stator(p_.machine, s.m, v), v, out);
}

std::string SyncMachine::rms_describe(Complex v, const double* y) const {
  return describe(unpack(y), v);
}

// ---- EMT face: a voltage behind the source reactance ------------------------------------------

void SyncMachine::emt_validate(const EmtAttachment& /*a*/) const {
  const SyncMachineParams& m = p_.machine;
  const double x_src = m.model == MachineModel::kSubtransient ? m.xd2_pu : m.xd1_pu;
  const std::string key = "machine." + name();
  if (m.x2_pu > 0.0 && m.x2_pu != x_src)
    throw InputError({}, key + ".x2_pu",
                     fmt::format("the EMT engine's machine is its phases behind x_src = {} pu "
                                 "(x″_d or x′_d): its negative-sequence reactance is x_src; leave "
                                 "x2_pu out or give {}",
                                 x_src, x_src));
}

double SyncMachine::Emt::phase_current(int ph) const {
  return coupled >= 0 ? circuit->coupled_current(coupled, ph) : circuit->current(el[ph]);
}

std::vector<EmtStepLimit> SyncMachine::emt_step_limits(const EmtAttachment& /*a*/) const {
  // The rotor, exciter and governor states are integrated explicitly (RK2) at the EMT step:
  // ten steps per their shortest time constant.
  const SyncMachineParams& m = p_.machine;
  std::vector<std::pair<double, std::string>> t;
  if (m.model != MachineModel::kClassical) {
    t.emplace_back(m.tq01_s, "T'q0");
    t.emplace_back(m.td01_s, "T'd0");
  }
  if (m.model == MachineModel::kSubtransient) {
    t.emplace_back(m.td02_s, "T''d0");
    t.emplace_back(m.tq02_s, "T''q0");
  }
  if (p_.has_exciter) {
    t.emplace_back(p_.exciter.t_a_s, "the exciter's T_A");
    t.emplace_back(p_.exciter.t_e_s, "the exciter's T_E");
    t.emplace_back(p_.exciter.t_f_s, "the exciter's T_F");
  }
  if (p_.has_governor) {
    t.emplace_back(p_.governor.t1_s, "the governor's T_1");
    t.emplace_back(p_.governor.t3_s, "the governor's T_3");
  }
  std::vector<EmtStepLimit> out;
  for (const auto& [tau, what] : t)
    out.push_back(
        {tau / 10.0, fmt::format("its explicit integration of {} = {:.3g} s", what, tau)});
  return out;
}

namespace {
// std::polar(1.0, a), which calls cos and sin, by one sincos: glibc's sincos is its sin and cos
// bit for bit (the same reduction and kernels; checked on 2·10^7 angles in ±10^4 rad), at about
// the cost of one of them.
Complex polar_sincos(double a) {
  double s = 0.0, c = 0.0;
  ::sincos(a, &s, &c);
  return {c, s};
}

// e^{j·ω0·t} of the last instant asked for: every machine's frame at an instant (before the
// step and after it) is one sincos, bit for bit unit_phasor's.
Complex grid_frame(double wt) {
  thread_local double last = 0.0;
  thread_local Complex value = unit_phasor(0.0);
  if (std::bit_cast<std::uint64_t>(wt) != std::bit_cast<std::uint64_t>(last)) {
    last = wt;
    value = unit_phasor(wt);
  }
  return value;
}
}  // namespace

const SyncMachine::Emt::Turn& SyncMachine::emt_turn(double delta) const {
  const Emt& e = emt_;
  const auto bits = std::bit_cast<std::uint64_t>(delta);
  for (int k = 0; k < e.turns; ++k)
    if (std::bit_cast<std::uint64_t>(e.turn[k].delta) == bits) return e.turn[k];
  Emt::Turn& t = e.turn[e.turn_next];
  e.turn_next = (e.turn_next + 1) % 3;
  e.turns = std::min(e.turns + 1, 3);
  t.delta = delta;
  t.to = polar_sincos(-(delta - kPi / 2.0));  // to_rotor's
  t.has_from = false;
  return t;
}

Complex SyncMachine::emt_from_rotor(Complex dq, double delta) const {
  const Emt::Turn& t = emt_turn(delta);
  if (!t.has_from) {
    auto& m = const_cast<Emt::Turn&>(t);
    m.from = polar_sincos(delta - kPi / 2.0);  // from_rotor's
    m.has_from = true;
  }
  return dq * t.from;
}

Complex SyncMachine::emt_source(const State& x, Complex i) const {
  const StatorSource src = stator_source(p_.machine, x.m);
  const Complex i_dq = emt_to_rotor(i, x.m.delta);
  // v_d = e_d − r_a·i_d + x_q·i_q = (e_d + (x_q − x_d)·i_q) − r_a·i_d + x_d·i_q: the source
  // behind r_a + j·x_d holds e_d + (x_q − x_d)·i_q on the d axis.
  const Complex e(src.e_dq.real() + (src.x_q - src.x_d) * i_dq.imag(), src.e_dq.imag());
  return emt_from_rotor(e, x.m.delta);
}

StatorSolution SyncMachine::emt_stator(const State& x, Complex v, Complex i) const {
  StatorSolution st;
  st.i = i;
  st.i_dq = emt_to_rotor(i, x.m.delta);
  st.v_dq = emt_to_rotor(v, x.m.delta);
  st.t_e = st.v_dq.real() * st.i_dq.real() + st.v_dq.imag() * st.i_dq.imag() +
           p_.machine.ra_pu * std::norm(i);
  return st;
}

void SyncMachine::emt_attach(const EmtAttachment& a) {
  Emt& e = emt_;
  e = Emt{};
  e.circuit = a.circuit;
  e.w0 = a.omega0_rad_s;
  e.h = a.step_s;
  e.x = s0_;
  e.v = v0_;
  e.i = i0_ / k_;
  const StatorSource src = stator_source(p_.machine, s0_.m);
  e.x_src = src.x_d;
  const Complex e0 = emt_source(e.x, e.i);
  // Machine pu to system pu: the voltage is the same, an impedance is divided by k.
  const double r = std::max(p_.machine.ra_pu, 1e-6) / k_, l = e.x_src / (e.w0 * k_);
  for (int ph = 0; ph < 3; ++ph) e.node[ph] = a.node[ph];
  if (a.unbalanced) {
    // The stator's zero sequence (SPEC.md §2b: self (Z0 + 2Z1)/3, mutual (Z0 − Z1)/3): a
    // solidly grounded neutral r_a + j·x0, or an ungrounded one (the default, as the RMS
    // engine's open zero sequence): a zero-sequence resistance of kOpenZeroSequenceR.
    constexpr double kOpenZeroSequenceR = 1e4;  // pu, system base
    const SyncMachineParams& m = p_.machine;
    const double r0 = m.grounded ? r : r + kOpenZeroSequenceR;
    const double l0 = m.grounded ? m.x0_pu / (e.w0 * k_) : l;
    EmtCircuit::Matrix3 rr{}, ll{};
    std::array<double, 3> e_abc{}, i_abc{};
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        rr[i][j] = i == j ? (r0 + 2.0 * r) / 3.0 : (r0 - r) / 3.0;
        ll[i][j] = i == j ? (l0 + 2.0 * l) / 3.0 : (l0 - l) / 3.0;
      }
      e_abc[i] = phase_value(e0, 0.0, i);
      i_abc[i] = phase_value(i0_, 0.0, i);
    }
    e.coupled = a.circuit->add_coupled_source({e.node[0], e.node[1], e.node[2]}, rr, ll, e_abc);
    a.circuit->set_coupled_initial_currents(e.coupled, i_abc);
    return;
  }
  for (int ph = 0; ph < 3; ++ph) {
    e.el[ph] = a.circuit->add_controlled_source(e.node[ph], r, l, phase_value(e0, 0.0, ph));
    a.circuit->set_initial_current(e.el[ph], phase_value(i0_, 0.0, ph));
  }
}

void SyncMachine::emt_before_step(double t_next) {
  Emt& e = emt_;
  // The states are at the circuit's time: the rotor angle advanced to t_next.
  State x = e.x;
  x.m.delta += (t_next - e.circuit->t()) * e.w0 * (x.m.omega - 1.0);
  double v_abc[3];
  phase_values_rot(emt_source(x, e.i), grid_frame(e.w0 * t_next), v_abc);
  if (e.coupled >= 0) {
    e.circuit->set_coupled_source_voltages(e.coupled, {v_abc[0], v_abc[1], v_abc[2]});
    return;
  }
  for (int ph = 0; ph < 3; ++ph) e.circuit->set_source_voltage(e.el[ph], v_abc[ph]);
}

void SyncMachine::emt_measure(double /*dt*/) {
  Emt& e = emt_;
  double v_abc[3], i_abc[3];
  for (int ph = 0; ph < 3; ++ph) {
    v_abc[ph] = e.circuit->voltage(e.node[ph]);
    i_abc[ph] = e.phase_current(ph);
  }
  const Complex rot = grid_frame(e.w0 * e.circuit->t());
  e.v = park_rot(v_abc, rot);
  e.i = park_rot(i_abc, rot) / k_;
}

void SyncMachine::emt_advance(double dt) {
  if (dt <= 0.0) return;
  Emt& e = emt_;
  const double vt = std::abs(e.v);
  auto step = [&](const State& a, double c, const State& d) {
    State r;
    r.m = axpy(a.m, c, d.m);
    r.e = {a.e.v_r + c * d.e.v_r, a.e.e_fd + c * d.e.e_fd, a.e.r_f + c * d.e.r_f};
    r.g = {a.g.x1 + c * d.g.x1, a.g.x2 + c * d.g.x2};
    return r;
  };
  // RK2 (midpoint) with the sampled terminal voltage and current held over the step.
  const State d1 = rates(e.x, emt_stator(e.x, e.v, e.i), vt);
  const State mid = step(e.x, 0.5 * dt, d1);
  const State d2 = rates(mid, emt_stator(mid, e.v, e.i), vt);
  e.x = step(e.x, dt, d2);
}

void SyncMachine::emt_guards(double /*t*/, double* g) const {
  guard_values(emt_.x, g);
}

void SyncMachine::emt_outputs(double /*t*/, double* out, bool metered_only) const {
  if (metered_only) {  // p, q and u, as outputs() computes them (st.i is the sampled current)
    const Complex s_out = emt_.v * std::conj(emt_.i) * p_.s_mva;
    out[kChP] = s_out.real();
    out[kChQ] = s_out.imag();
    out[kChU] = std::abs(emt_.v);
    return;
  }
  outputs(emt_.x, emt_stator(emt_.x, emt_.v, emt_.i), emt_.v, out);
}

bool SyncMachine::emt_bus_currents(double i_abc[3]) const {
  for (int ph = 0; ph < 3; ++ph) i_abc[ph] = emt_.phase_current(ph);
  return true;
}

std::string SyncMachine::check(const State& x) const {
  const double t_m = mech_torque(x);
  for (const auto& [what, v] :
       {std::pair{"delta", x.m.delta}, std::pair{"omega", x.m.omega}, std::pair{"e1_q", x.m.eq1},
        std::pair{"e1_d", x.m.ed1}, std::pair{"psi_1d", x.m.psi1d}, std::pair{"psi_2q", x.m.psi2q},
        std::pair{"v_r", x.e.v_r}, std::pair{"e_fd", x.e.e_fd}, std::pair{"r_f", x.e.r_f},
        std::pair{"valve", x.g.x1}, std::pair{"turbine", x.g.x2}, std::pair{"T_m", t_m}})
    if (!std::isfinite(v)) return fmt::format("machine {}: {} = {}", name(), what, v);
  // Half the synchronous speed away from it: diverged (a pole slip stays far below this).
  if (std::fabs(x.m.omega - 1.0) > 0.5)
    return fmt::format("machine {}: speed = {:.4g} pu", name(), x.m.omega);
  // A hundred times the rating (the dispatch is at most 10·s_mva): no turbine delivers it, and
  // no field or flux of a machine reaches a hundred times its nominal value.
  constexpr double kMaxPu = 100.0;
  if (std::fabs(t_m) > kMaxPu)
    return fmt::format("machine {}: mechanical torque T_m = {:.4g} pu (machine base)", name(), t_m);
  for (const auto& [what, v] :
       {std::pair{"E'_q", x.m.eq1}, std::pair{"E'_d", x.m.ed1}, std::pair{"psi_1d", x.m.psi1d},
        std::pair{"psi_2q", x.m.psi2q}, std::pair{"E_fd", field_voltage(x)}})
    if (std::fabs(v) > kMaxPu) return fmt::format("machine {}: {} = {:.4g} pu", name(), what, v);
  return "";
}

std::string SyncMachine::rms_check(Complex /*v*/, const double* y) const {
  return check(unpack(y));
}

std::string SyncMachine::emt_check() const {
  return check(emt_.x);
}

std::string SyncMachine::emt_describe() const {
  return describe(emt_.x, emt_.v);
}

}  // namespace ibrsim
