// The converter device: steady state, phasor face, discrete logic and outputs. The EMT face is in
// gfl_converter_emt.cc.
#include "devices/gfl_converter/gfl_converter.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "control/negative_sequence.h"
#include "core/error.h"
#include "devices/gfl_converter/ideal_converter.h"

namespace ibrsim {

namespace {
// A first-order lag T·x' = u − x; T = 0 makes it the algebraic x = u.
double lag_residual(double tau, double x, double xp, double u) {
  return tau > 0.0 ? tau * xp - (u - x) : x - u;
}
}  // namespace

GflConverter::GflConverter(const GflConverterParams& p, const SystemBase& base)
    : Device(p.name, p.bus),
      p_(p),
      base_(base),
      k_(p.s_mva / base.s_base_mva),
      reference_(p.lvrt.reference) {
  const ConverterDynamics& d = p_.dynamics;
  const bool tm = d.measurement_tau_s > 0.0, td = d.delay_s > 0.0, ti = d.current_tau_s > 0.0;
  vars_ = {{"delta", "rad", true}, {"pll_integrator", "rad/s", true},
           {"u_d_meas", "pu", tm}, {"u_q_meas", "pu", tm},
           {"delay1_d", "pu", td}, {"delay1_q", "pu", td},
           {"delay2_d", "pu", td}, {"delay2_q", "pu", td},
           {"i_d", "pu", ti},      {"i_q", "pu", ti}};
  if (p_.dc_link.enabled) {
    vars_.push_back({"u_dc", "pu", true});
    vars_.push_back({"dc_pi_integrator", "pu", true});
  }
  if (p_.lvrt.negative_sequence.law != NegativeSequenceLaw::kNone) {
    neg_off_ = static_cast<int>(vars_.size());
    vars_.insert(vars_.end(), {{"u2_re_meas", "pu", tm},
                               {"u2_im_meas", "pu", tm},
                               {"delay1_i2_re", "pu", td},
                               {"delay1_i2_im", "pu", td},
                               {"delay2_i2_re", "pu", td},
                               {"delay2_i2_im", "pu", td},
                               {"i2_re", "pu", ti},
                               {"i2_im", "pu", ti}});
  }
  channels_ = {{"delta_deg", "deg"},
               {"omega_rad_s", "rad/s"},
               {"theta_v_deg", "deg"},
               {"u_pu", "pu", true},
               {"p_mw", "MW", true},
               {"q_mvar", "MVAr", true},
               {"i_d_pu", "pu"},
               {"i_q_pu", "pu"},
               {"lvrt_active", "", false, true},
               {"decoupled_active", "", false, true},
               {"i_pu", "pu"}};
  if (p_.dc_link.enabled) channels_.push_back({"u_dc_pu", "pu"});

  auto add = [&](Guard id, const char* name, GuardDirection dir, bool kink) {
    guards_.push_back({name, dir, kink});
    guard_ids_.push_back(id);
  };
  const LvrtParams& l = p_.lvrt;
  if (l.strategy != LvrtStrategy::kNone) {
    add(kGuardEntry, "lvrt_entry", GuardDirection::kFalling, false);
    add(kGuardRecovered, "lvrt_recovered", GuardDirection::kRising, false);
    if (l.exit_hold_s > 0.0) {
      add(kGuardSagDuringHold, "lvrt_sag_during_hold", GuardDirection::kFalling, false);
      add(kGuardHoldExpired, "lvrt_hold_expired", GuardDirection::kRising, false);
    }
    if (l.strategy == LvrtStrategy::kDecoupled) {
      if (l.activation == DecoupledActivation::kTimer)
        add(kGuardActivationDue, "decoupled_due", GuardDirection::kRising, false);
      add(kGuardReleaseAbove, "release_above", GuardDirection::kFalling, false);
      add(kGuardReleaseBelow, "release_below", GuardDirection::kRising, false);
      if (l.release_hold_s > 0.0) {
        add(kGuardLeftBandAbove, "release_band_left_above", GuardDirection::kRising, false);
        add(kGuardLeftBandBelow, "release_band_left_below", GuardDirection::kFalling, false);
        add(kGuardReleaseHoldExpired, "release_hold_expired", GuardDirection::kRising, false);
      }
    }
    add(kGuardQSaturation, "q_saturation", GuardDirection::kEither, true);
    add(kGuardDLimit, "d_limit", GuardDirection::kEither, true);
  }
  if (p_.dc_link.enabled) {
    if (p_.dc_link.chopper) add(kGuardChopper, "chopper", GuardDirection::kEither, true);
    add(kGuardDcClamp, "dc_pi_clamp", GuardDirection::kEither, true);
  }
}

// ---- Steady state ---------------------------------------------------------------------------

bool GflConverter::steady_guess(const Thevenin& alone, double* x, Complex* v_guess) const {
  const IdealConverter ic{alone, k_, p_.refs, p_.lvrt};
  const auto pts = aligned_points(ic);
  if (pts.empty()) {
    x[0] = std::arg(alone.u_pu);
    return false;
  }
  *v_guess = pts.front().u_c;
  x[0] = std::arg(*v_guess);
  return true;
}

Complex GflConverter::steady_equations(Complex v, const double* x, double* r) const {
  const DqCurrent i = steady_current(p_, std::abs(v));
  r[0] = (v * unit_phasor(-x[0])).imag();  // aligned: U_cq = 0
  return k_ * Complex(i.d, i.q) * unit_phasor(x[0]);
}

void GflConverter::set_operating_point(Complex v, const double* x) {
  // U_cq = 0 also holds with the PLL frame opposite the voltage (U_cd < 0, θ_v = ±180°): an
  // equilibrium the PLL's negative gain there makes unstable, which no converter operates at.
  // Refused as analyze refuses it (eqs. 2-3 have no aligned solution).
  if (!((v * unit_phasor(-x[0])).real() > 0.0))
    throw NumericalError(
        0.0,
        fmt::format("converter '{}': U_c = {:.4g} pu at {:.1f} deg, the PLL at "
                    "{:.1f} deg",
                    p_.name, std::abs(v), rad_to_deg(std::arg(v)), rad_to_deg(x[0])),
        "no pre-fault operating point: the only steady state has the PLL "
        "frame opposite the voltage (theta_v = 180 deg); the reference current "
        "cannot be injected into this network (eqs. 2-3 have no aligned "
        "solution)",
        NumericalError::Kind::kNoSolution);
  v0_ = v;
  delta0_ = x[0];
  const double u = std::abs(v);
  // The levels in force from here on: measured against this voltage when so chosen.
  lvrt_shift_pu_ = reference_ == LvrtReference::kPreFault ? u - 1.0 : 0.0;
  p_.lvrt = lvrt_in_force(p_.lvrt, u);
  i0_ = steady_current(p_, u);
  lvrt0_ = p_.lvrt.strategy != LvrtStrategy::kNone && u < p_.lvrt.u_low_pu;
  // P_in held at the pre-fault converter power (converter base).
  p_in_ = (v * std::conj(operating_injection())).real() / k_;
  logic_ = LvrtLogic{};
  if (lvrt0_) enter_lvrt(logic_, 0.0);  // in LVRT from the start (U_c0 < U_low)
}

Complex GflConverter::operating_injection() const {
  return k_ * Complex(i0_.d, i0_.q) * unit_phasor(delta0_);
}

// ---- Phasor face ----------------------------------------------------------------------------

void GflConverter::rms_initial(double* y) const {
  const Complex u_pll = v0_ * unit_phasor(-delta0_);
  y[kDelta] = delta0_;
  y[kPllIntegrator] = 0.0;
  y[kUdMeas] = u_pll.real();
  y[kUqMeas] = u_pll.imag();
  for (int k : {kDelay1D, kDelay2D, kId}) y[k] = i0_.d;
  for (int k : {kDelay1Q, kDelay2Q, kIq}) y[k] = i0_.q;
  if (p_.dc_link.enabled) {
    y[kUdc] = 1.0;
    y[kDcIntegrator] = 0.0;
  }
  if (neg_off_ >= 0) std::fill(y + neg_off_, y + neg_off_ + 8, 0.0);  // balanced pre-fault
}

GflConverter::Signals GflConverter::rms_signals(Complex v, const double* y) const {
  Signals s;
  s.delta = y[kDelta];
  s.rot = unit_phasor(s.delta);  // PLL frame -> system frame
  s.u_pll = v * std::conj(s.rot);
  s.omega = pll_omega(p_.pll, {s.delta, y[kPllIntegrator]}, s.u_pll.imag());
  const bool filtered = p_.dynamics.measurement_tau_s > 0.0;
  const double ud = filtered ? y[kUdMeas] : s.u_pll.real();
  const double uq = filtered ? y[kUqMeas] : s.u_pll.imag();
  s.u_meas = std::sqrt(ud * ud + uq * uq);  // pu magnitudes: no overflow to guard against
  s.theta_meas = std::atan2(uq, ud);
  s.i = {y[kId], y[kIq]};
  if (p_.dc_link.enabled) {
    s.u_dc = y[kUdc];
    s.x_dc = y[kDcIntegrator];
  }
  s.i_d_ref = gfl_d_reference(p_, s.u_dc, s.x_dc);
  return s;
}

Complex GflConverter::rms_residual(double t, Complex v, const double* y, const double* yp,
                                   double* r) const {
  Complex i2;
  return rms_residual_unbalanced(t, v, 0.0, y, yp, r, &i2);
}

Complex GflConverter::rms_residual_unbalanced(double /*t*/, Complex v, Complex v2, const double* y,
                                              const double* yp, double* r, Complex* i2) const {
  const ConverterDynamics& d = p_.dynamics;
  const Signals s = rms_signals(v, y);
  // Eq. (1): the PLL sees the instantaneous U_cq.
  r[kDelta] = yp[kDelta] - s.omega;
  r[kPllIntegrator] = yp[kPllIntegrator] - p_.pll.ki * s.u_pll.imag();
  r[kUdMeas] = lag_residual(d.measurement_tau_s, y[kUdMeas], yp[kUdMeas], s.u_pll.real());
  r[kUqMeas] = lag_residual(d.measurement_tau_s, y[kUqMeas], yp[kUqMeas], s.u_pll.imag());
  DqCurrent cmd = gfl_current_command(p_, s.u_meas, s.theta_meas, logic_.mode, s.i_d_ref);
  // Transport delay: two lags of T_d/2 (same mean delay, no overshoot); then the current lag.
  const double td = d.delay_s / 2.0;
  *i2 = 0.0;
  Complex i2_sys = 0.0;
  if (neg_off_ >= 0) {
    const double* yn = y + neg_off_;
    const double* ypn = yp + neg_off_;
    double* rn = r + neg_off_;
    const double tm = d.measurement_tau_s;
    rn[0] = lag_residual(tm, yn[0], ypn[0], v2.real());
    rn[1] = lag_residual(tm, yn[1], ypn[1], v2.imag());
    const Complex u2m = tm > 0.0 ? Complex(yn[0], yn[1]) : v2;
    // The negative-sequence command, limited with the positive one on the largest phase current.
    const NegativeSequenceParams& ns = p_.lvrt.negative_sequence;
    const Complex i1c = Complex(cmd.d, cmd.q) * s.rot;
    const SequenceCurrents lim =
        limit_phase_currents(ns, i1c, negative_sequence_command(ns, u2m), p_.refs.i_max_pu);
    if (ns.priority == CurrentPriority::kProportional && std::abs(i1c) > 0.0) {
      const double f = std::abs(lim.i1) / std::abs(i1c);
      cmd.d *= f;
      cmd.q *= f;
    }
    rn[2] = lag_residual(td, yn[2], ypn[2], lim.i2.real());
    rn[3] = lag_residual(td, yn[3], ypn[3], lim.i2.imag());
    rn[4] = lag_residual(td, yn[4], ypn[4], yn[2]);
    rn[5] = lag_residual(td, yn[5], ypn[5], yn[3]);
    rn[6] = lag_residual(d.current_tau_s, yn[6], ypn[6], yn[4]);
    rn[7] = lag_residual(d.current_tau_s, yn[7], ypn[7], yn[5]);
    i2_sys = k_ * Complex(yn[6], yn[7]);
    *i2 = i2_sys;
  }
  r[kDelay1D] = lag_residual(td, y[kDelay1D], yp[kDelay1D], cmd.d);
  r[kDelay1Q] = lag_residual(td, y[kDelay1Q], yp[kDelay1Q], cmd.q);
  r[kDelay2D] = lag_residual(td, y[kDelay2D], yp[kDelay2D], y[kDelay1D]);
  r[kDelay2Q] = lag_residual(td, y[kDelay2Q], yp[kDelay2Q], y[kDelay1Q]);
  r[kId] = lag_residual(d.current_tau_s, y[kId], yp[kId], y[kDelay2D]);
  r[kIq] = lag_residual(d.current_tau_s, y[kIq], yp[kIq], y[kDelay2Q]);
  const Complex i_sys = k_ * Complex(s.i.d, s.i.q) * s.rot;
  if (p_.dc_link.enabled) {
    const double h = p_.dc_link.energy_time_s(p_.s_mva);
    // Both sequences' power (amplitude-invariant components: P = Re(V1·I1* + V2·I2*)).
    const double p_c = (v * std::conj(i_sys) + v2 * std::conj(i2_sys)).real() / k_;
    r[kUdc] = 2.0 * h * s.u_dc * yp[kUdc] - (p_in_ - p_c - dc_chopper_power(p_.dc_link, s.u_dc));
    r[kDcIntegrator] =
        yp[kDcIntegrator] - dc_pi_integrator_rate(p_, s.u_dc, s.x_dc, logic_.mode.lvrt_active);
  }
  return i_sys;
}

RmsPattern GflConverter::rms_pattern() const {
  RmsPattern pat;
  auto dep = [&](int row, int col) { pat.entries.emplace_back(row, col); };
  const bool dc = p_.dc_link.enabled;
  // U in the PLL frame: the bus voltage and δ.
  auto frame = [&](int row) {
    dep(row, kBusVoltageRe);
    dep(row, kBusVoltageIm);
    dep(row, kDelta);
  };
  frame(kDelta);
  dep(kDelta, kPllIntegrator);
  frame(kPllIntegrator);
  dep(kPllIntegrator, kPllIntegrator);
  for (int k : {kUdMeas, kUqMeas}) {
    frame(k);
    dep(k, k);
  }
  // The command: measured U and θ (filtered, or the frame's when unfiltered), the LVRT law, the
  // d reference from the DC PI.
  for (int k : {kDelay1D, kDelay1Q}) {
    frame(k);
    dep(k, kUdMeas);
    dep(k, kUqMeas);
    dep(k, k);
    if (dc) {
      dep(k, kUdc);
      dep(k, kDcIntegrator);
    }
  }
  for (auto [k, from] : {std::pair{kDelay2D, kDelay1D}, std::pair{kDelay2Q, kDelay1Q},
                         std::pair{kId, kDelay2D}, std::pair{kIq, kDelay2Q}}) {
    dep(k, from);
    dep(k, k);
  }
  if (dc) {
    frame(kUdc);  // P_c
    for (int k : {kId, kIq, kUdc, kDcIntegrator}) dep(kUdc, k);
    for (int k : {kUdc, kDcIntegrator}) dep(kDcIntegrator, k);
  }
  pat.injection = {kDelta, kId, kIq};
  if (neg_off_ >= 0) {
    const int n = neg_off_;
    for (int k : {n, n + 1}) {
      dep(k, kNegativeVoltageRe);
      dep(k, kNegativeVoltageIm);
      dep(k, k);
    }
    // The limited commands: the negative-sequence command's inputs and the positive one's.
    for (int k : {n + 2, n + 3, int{kDelay1D}, int{kDelay1Q}}) {
      frame(k);
      for (int c : {int{kUdMeas}, int{kUqMeas}, n, n + 1, kNegativeVoltageRe, kNegativeVoltageIm})
        dep(k, c);
      if (dc) {
        dep(k, kUdc);
        dep(k, kDcIntegrator);
      }
      dep(k, k);
    }
    for (auto [k, from] : {std::pair{n + 4, n + 2}, std::pair{n + 5, n + 3},
                           std::pair{n + 6, n + 4}, std::pair{n + 7, n + 5}}) {
      dep(k, from);
      dep(k, k);
    }
    if (dc)
      for (int c : {kNegativeVoltageRe, kNegativeVoltageIm, n + 6, n + 7}) dep(kUdc, c);
    pat.negative_injection = {n + 6, n + 7};
  }
  return pat;
}

void GflConverter::rms_guards(double t, Complex v, const double* y, double* g) const {
  guard_values(t, rms_signals(v, y), g);
}

std::string GflConverter::rms_settle(double t, Complex v, const double* y) {
  return settle(t, rms_signals(v, y));
}

void GflConverter::rms_outputs(double /*t*/, Complex v, const double* y, double* out) const {
  outputs(rms_signals(v, y), out);
}

std::string GflConverter::rms_describe(Complex v, const double* y) const {
  return describe(rms_signals(v, y));
}

// ---- Discrete logic -------------------------------------------------------------------------

void GflConverter::guard_values(double t, const Signals& s, double* g, bool kinks) const {
  const LvrtParams& l = p_.lvrt;
  const LvrtMode& m = logic_.mode;
  const double i_max = p_.refs.i_max_pu;
  for (std::size_t k = 0; k < guard_ids_.size(); ++k) {
    double v = 1.0;  // unarmed
    if (!kinks && guards_[k].kink) {
      g[k] = v;
      continue;
    }
    switch (guard_ids_[k]) {
      case kGuardEntry:
        if (!m.lvrt_active) v = s.u_meas - l.u_low_pu;
        break;
      case kGuardRecovered:
        if (m.lvrt_active && !exit_hold_running(logic_)) v = s.u_meas - lvrt_exit_level_pu(l);
        break;
      case kGuardSagDuringHold:
        if (exit_hold_running(logic_)) v = s.u_meas - lvrt_exit_level_pu(l);
        break;
      case kGuardHoldExpired:
        if (exit_hold_running(logic_)) v = t - (logic_.above_since_s + l.exit_hold_s);
        break;
      case kGuardActivationDue:
        if (m.lvrt_active && !m.decoupled_active) v = t - decoupled_due_s(logic_, l);
        break;
      case kGuardReleaseAbove:
        if (release_armed(logic_) && !release_hold_running(logic_))
          v = s.theta_meas - deg_to_rad(l.release_theta_deg);
        break;
      case kGuardReleaseBelow:
        if (release_armed(logic_) && !release_hold_running(logic_))
          v = s.theta_meas + deg_to_rad(l.release_theta_deg);
        break;
      case kGuardLeftBandAbove:
        if (release_hold_running(logic_)) v = s.theta_meas - deg_to_rad(l.release_theta_deg);
        break;
      case kGuardLeftBandBelow:
        if (release_hold_running(logic_)) v = s.theta_meas + deg_to_rad(l.release_theta_deg);
        break;
      case kGuardReleaseHoldExpired:
        if (release_hold_running(logic_)) v = t - (logic_.in_band_since_s + l.release_hold_s);
        break;
      case kGuardQSaturation:
        if (m.lvrt_active) v = l.k_q * (l.u_low_pu - s.u_meas) - i_max;
        break;
      case kGuardDLimit:
        if (m.lvrt_active) {
          const double iq = std::min(std::max(0.0, l.k_q * (l.u_low_pu - s.u_meas)), i_max);
          v = std::sqrt(std::max(0.0, i_max * i_max - iq * iq)) - s.i_d_ref;
        }
        break;
      case kGuardChopper:
        v = s.u_dc - p_.dc_link.chopper_u_on_pu;
        break;
      case kGuardDcClamp: {
        // The DC PI's clamp: a kink in I_cd,ref and in the back-calculation.
        const double raw = dc_pi_unclamped(p_, s.u_dc, s.x_dc);
        v = raw < 0.5 * i_max ? raw : raw - i_max;
        break;
      }
    }
    g[k] = v;
  }
}

std::string GflConverter::fire(int k, int direction, double t) {
  const LvrtParams& l = p_.lvrt;
  LvrtMode& m = logic_.mode;
  switch (guard_ids_[k]) {
    case kGuardEntry:
      if (m.lvrt_active) return "";
      enter_lvrt(logic_, t);
      return "LVRT entry";
    case kGuardRecovered:
      if (!m.lvrt_active || exit_hold_running(logic_)) return "";
      voltage_recovered(logic_, l, t);
      return m.lvrt_active ? "voltage recovered, exit hold started" : "LVRT exit";
    case kGuardSagDuringHold:
      if (!exit_hold_running(logic_)) return "";
      voltage_sagged_again(logic_);
      return "voltage sagged again during exit hold";
    case kGuardHoldExpired:
      if (!exit_hold_running(logic_)) return "";
      exit_lvrt(logic_);
      return "LVRT exit";
    case kGuardActivationDue:
      if (!m.lvrt_active || m.decoupled_active) return "";
      activate_decoupled(logic_, l);
      return "decoupled compensation on";
    case kGuardReleaseAbove:
    case kGuardReleaseBelow:
      if (!release_armed(logic_) || release_hold_running(logic_)) return "";
      release_band_entered(logic_, l, t);
      return m.decoupled_active ? "PLL error inside the release band, release hold started"
                                : "decoupled compensation released";
    case kGuardLeftBandAbove:
    case kGuardLeftBandBelow:
      if (!release_hold_running(logic_)) return "";
      release_band_left(logic_);
      return "PLL error left the release band during the release hold";
    case kGuardReleaseHoldExpired:
      if (!release_hold_running(logic_)) return "";
      release_decoupled(logic_);
      return "decoupled compensation released";
    case kGuardQSaturation:
      return direction > 0 ? "q-axis current saturates at I_max" : "q-axis current leaves I_max";
    case kGuardDLimit:
      return direction > 0 ? "d-axis current back at its reference"
                           : "d-axis current limited by I_max";
    case kGuardChopper:
    case kGuardDcClamp:
      return "";
  }
  return "";
}

std::string GflConverter::on_fault_cleared(double /*t*/) {
  return lvrt_fault_cleared(logic_, p_.lvrt) ? "decoupled compensation on" : "";
}

std::string GflConverter::settle(double t, const Signals& s) {
  const LvrtMode before = logic_.mode;
  settle_lvrt_logic(logic_, p_.lvrt, t, s.u_meas, s.theta_meas);
  const LvrtMode& after = logic_.mode;
  std::string what;
  if (after.lvrt_active != before.lvrt_active)
    what = after.lvrt_active ? "LVRT entry" : "LVRT exit";
  if (after.decoupled_active != before.decoupled_active)
    what +=
        std::string(what.empty() ? "" : ", ") +
        (after.decoupled_active ? "decoupled compensation on" : "decoupled compensation released");
  return what;
}

void GflConverter::outputs(const Signals& s, double* out, bool metered_only) const {
  const Complex sp = k_ * s.u_pll * std::conj(Complex(s.i.d, s.i.q));  // system pu
  out[kChU] = std::sqrt(std::norm(s.u_pll));  // pu: no overflow to guard against
  out[kChP] = sp.real() * base_.s_base_mva;
  out[kChQ] = sp.imag() * base_.s_base_mva;
  if (metered_only) return;
  out[kChDelta] = rad_to_deg(s.delta);
  out[kChOmega] = s.omega;
  out[kChThetaV] = rad_to_deg(std::arg(s.u_pll));
  out[kChId] = s.i.d;
  out[kChIq] = s.i.q;
  out[kChLvrt] = logic_.mode.lvrt_active ? 1.0 : 0.0;
  out[kChDecoupled] = logic_.mode.decoupled_active ? 1.0 : 0.0;
  out[kChI] = std::sqrt(s.i.d * s.i.d + s.i.q * s.i.q);
  if (p_.dc_link.enabled) out[kChUdc] = s.u_dc;
}

std::string GflConverter::describe(const Signals& s) const {
  std::string out = fmt::format(
      "converter {}: U_c = {:.4f} pu, delta_c = {:.2f} deg, theta_v = {:.2f} deg, I_cd = {:.4f}, "
      "I_cq = {:.4f}",
      name(), std::abs(s.u_pll), rad_to_deg(s.delta), rad_to_deg(std::arg(s.u_pll)), s.i.d, s.i.q);
  if (p_.dc_link.enabled) out += fmt::format(", u_dc = {:.4f} pu", s.u_dc);
  return out;
}

}  // namespace ibrsim
