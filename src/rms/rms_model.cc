#include "rms/rms_model.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <fmt/format.h>
#include <Eigen/Dense>

#include "core/error.h"

namespace ibrsim {

namespace {
Complex port_voltage(const double* y, std::size_t p) {
  return {y[2 * p], y[2 * p + 1]};
}

// A motor's variables: the slip, and for the third-order model E' (re, im).
int motor_vars(const InductionMotorParams& m) {
  return m.model == MotorModel::kThirdOrder ? 3 : 1;
}

// A first-order lag T·x' = u − x; T = 0 makes it the algebraic x = u.
double lag_residual(double tau, double x, double xp, double u) {
  return tau > 0.0 ? tau * xp - (u - x) : x - u;
}
}  // namespace

RmsModel::RmsModel(const Scenario& s, PortNetwork& ports, const SteadyState& ss)
    : s_(&s), ports_(&ports) {
  const int np = static_cast<int>(ports.size());
  int off = 2 * np;
  for (const auto& cp : s.converters) {
    conv_off_.push_back(off);
    off += cp.dc_link.enabled ? kConverterVars : kConverterVarsNoDc;
  }
  for (const auto& mp : s.motors) {
    motor_off_.push_back(off);
    off += motor_vars(mp);
  }
  n_ = off;
  y0_.assign(n_, 0.0);
  diff_.assign(n_, 0.0);
  for (int p = 0; p < np; ++p) {
    y0_[2 * p] = ss.v_port[p].real();
    y0_[2 * p + 1] = ss.v_port[p].imag();
  }
  for (std::size_t c = 0; c < s.converters.size(); ++c) {
    const auto& cp = s.converters[c];
    converters_.push_back(&cp);
    const int o = converter_offset(c);
    const Complex v = ss.v_port[ports.converter_port(c)];
    const Complex u_pll = v * unit_phasor(-ss.converter_delta[c]);
    const DqCurrent i = ss.converter_i[c];
    y0_[o + kDelta] = ss.converter_delta[c];
    y0_[o + kUdMeas] = u_pll.real();
    y0_[o + kUqMeas] = u_pll.imag();
    for (int k : {kDelay1D, kDelay2D, kId}) y0_[o + k] = i.d;
    for (int k : {kDelay1Q, kDelay2Q, kIq}) y0_[o + k] = i.q;
    if (cp.dc_link.enabled) y0_[o + kUdc] = 1.0;
    const ConverterDynamics& d = cp.dynamics;
    diff_[o + kDelta] = diff_[o + kPllIntegrator] = 1.0;
    diff_[o + kUdMeas] = diff_[o + kUqMeas] = d.measurement_tau_s > 0.0;
    for (int k : {kDelay1D, kDelay1Q, kDelay2D, kDelay2Q}) diff_[o + k] = d.delay_s > 0.0;
    diff_[o + kId] = diff_[o + kIq] = d.current_tau_s > 0.0;
    if (cp.dc_link.enabled) diff_[o + kUdc] = diff_[o + kDcIntegrator] = 1.0;
    // P_in held at the pre-fault converter power (converter base).
    const double k = cp.s_mva / s.base.s_base_mva;
    const Complex i_sys = k * Complex(i.d, i.q) * unit_phasor(ss.converter_delta[c]);
    p_in_.push_back((v * std::conj(i_sys)).real() / k);
    i_d0_.push_back(cp.refs.i_d_ref_pu);
    LvrtLogic logic;
    if (ss.converter_lvrt[c]) enter_lvrt(logic, 0.0);  // in LVRT from the start (U_c0 < U_low)
    logic_.push_back(logic);
  }
  for (std::size_t m = 0; m < s.motors.size(); ++m) {
    const int o = motor_offset(m);
    const auto& mp = s.motors[m];
    y0_[o] = ss.motor_slip[m];
    diff_[o] = 1.0;
    motor_t0_.push_back(ss.motor_t0[m]);
    if (mp.model == MotorModel::kThirdOrder) {
      const Complex e =
          motor_third_order_steady_emf(mp, ss.motor_slip[m], ss.v_port[ports.motor_port(m)]);
      y0_[o + 1] = e.real();
      y0_[o + 2] = e.imag();
      diff_[o + 1] = diff_[o + 2] = 1.0;
    }
  }
  set_faults(std::vector<bool>(s.faults.size(), false));
  if (!s.faults.empty()) clearing_s_ = s.faults.front().clearing_s();
}

void RmsModel::set_faults(const std::vector<bool>& active, const std::vector<bool>& tripped) {
  active_faults_ = active;
  tripped_ = tripped;
  tripped_.resize(active.size(), false);
  eq_ = &ports_->equivalent(active_faults_, tripped_);
}

ConverterView RmsModel::converter(std::size_t c, const double* y) const {
  const GflConverterParams& cp = *converters_[c];
  const int o = converter_offset(c);
  ConverterView v;
  v.v = port_voltage(y, ports_->converter_port(c));
  v.delta = y[o + kDelta];
  const Complex rot = unit_phasor(v.delta);  // PLL frame -> system frame
  const Complex u_pll = v.v * std::conj(rot);
  v.u_pll = u_pll;
  v.omega = pll_omega(cp.pll, {v.delta, y[o + kPllIntegrator]}, u_pll.imag());
  const bool filtered = cp.dynamics.measurement_tau_s > 0.0;
  const double ud = filtered ? y[o + kUdMeas] : u_pll.real();
  const double uq = filtered ? y[o + kUqMeas] : u_pll.imag();
  v.u_meas = std::sqrt(ud * ud + uq * uq);  // pu magnitudes: no overflow to guard against
  v.theta_meas = std::atan2(uq, ud);
  v.i = {y[o + kId], y[o + kIq]};
  const double k = cp.s_mva / s_->base.s_base_mva;
  v.i_sys = k * Complex(v.i.d, v.i.q) * rot;
  const Complex sp = v.v * std::conj(v.i_sys);
  v.p_pu = sp.real();
  v.q_pu = sp.imag();
  v.u_dc = cp.dc_link.enabled ? y[o + kUdc] : 1.0;
  v.i_d_ref = gfl_d_reference(cp, v.u_dc, cp.dc_link.enabled ? y[o + kDcIntegrator] : 0.0);
  return v;
}

void RmsModel::residual(double /*t*/, const double* y, const double* yp, double* r) const {
  const std::size_t np = ports_->size();
  std::vector<Complex>& inj = injection_;
  inj.assign(np, 0.0);
  for (std::size_t c = 0; c < converters_.size(); ++c) {
    const GflConverterParams& cp = *converters_[c];
    const ConverterDynamics& d = cp.dynamics;
    const int o = converter_offset(c);
    const ConverterView v = converter(c, y);
    const Complex u_pll = v.u_pll;
    // Eq. (1): the PLL sees the instantaneous U_cq.
    r[o + kDelta] = yp[o + kDelta] - v.omega;
    r[o + kPllIntegrator] = yp[o + kPllIntegrator] - cp.pll.ki * u_pll.imag();
    r[o + kUdMeas] =
        lag_residual(d.measurement_tau_s, y[o + kUdMeas], yp[o + kUdMeas], u_pll.real());
    r[o + kUqMeas] =
        lag_residual(d.measurement_tau_s, y[o + kUqMeas], yp[o + kUqMeas], u_pll.imag());
    const DqCurrent cmd =
        gfl_current_command(cp, v.u_meas, v.theta_meas, logic_[c].mode, v.i_d_ref);
    // Transport delay: two lags of T_d/2 (same mean delay, no overshoot); then the current lag.
    const double td = d.delay_s / 2.0;
    r[o + kDelay1D] = lag_residual(td, y[o + kDelay1D], yp[o + kDelay1D], cmd.d);
    r[o + kDelay1Q] = lag_residual(td, y[o + kDelay1Q], yp[o + kDelay1Q], cmd.q);
    r[o + kDelay2D] = lag_residual(td, y[o + kDelay2D], yp[o + kDelay2D], y[o + kDelay1D]);
    r[o + kDelay2Q] = lag_residual(td, y[o + kDelay2Q], yp[o + kDelay2Q], y[o + kDelay1Q]);
    r[o + kId] = lag_residual(d.current_tau_s, y[o + kId], yp[o + kId], y[o + kDelay2D]);
    r[o + kIq] = lag_residual(d.current_tau_s, y[o + kIq], yp[o + kIq], y[o + kDelay2Q]);
    if (cp.dc_link.enabled) {
      const double k = cp.s_mva / s_->base.s_base_mva;
      const double h = cp.dc_link.energy_time_s(cp.s_mva);
      const double p_c = v.p_pu / k;
      r[o + kUdc] =
          2.0 * h * v.u_dc * yp[o + kUdc] - (p_in_[c] - p_c - dc_chopper_power(cp.dc_link, v.u_dc));
      r[o + kDcIntegrator] =
          yp[o + kDcIntegrator] -
          dc_pi_integrator_rate(cp, v.u_dc, y[o + kDcIntegrator], logic_[c].mode.lvrt_active);
    }
    inj[ports_->converter_port(c)] += v.i_sys;
  }
  for (std::size_t m = 0; m < s_->motors.size(); ++m) {
    const InductionMotorParams& mp = s_->motors[m];
    const int o = motor_offset(m);
    const std::size_t p = ports_->motor_port(m);
    const Complex v = port_voltage(y, p);
    const double slip = y[o];
    const double k = mp.s_mva / s_->base.s_base_mva;
    double t_e = 0.0;
    if (mp.model == MotorModel::kThirdOrder) {
      const Complex e(y[o + 1], y[o + 2]);
      inj[p] -= k * motor_third_order_current_pu(mp, v, e);
      t_e = motor_third_order_torque_pu(mp, v, e);
      const Complex de = motor_third_order_emf_rate(mp, slip, v, e, s_->base.f_hz);
      r[o + 1] = yp[o + 1] - de.real();
      r[o + 2] = yp[o + 2] - de.imag();
    } else {
      inj[p] -= v * motor_admittance_system_pu(mp, slip, s_->base.s_base_mva);
      t_e = motor_electrical_torque_pu(mp, slip, std::abs(v));
    }
    // 2H·ds/dt = T_m − T_e. A stalled rotor (s >= 1) is held by the load: the load torque is
    // reactive at standstill and cannot drive the rotor backwards.
    double net = motor_mechanical_torque_pu(mp, motor_t0_[m], slip) - t_e;
    if (slip >= 1.0) net = std::min(net, 0.0);
    r[o] = 2.0 * mp.h_s * yp[o] - net;
  }
  const PortEquivalent& eq = *eq_;
  for (std::size_t p = 0; p < np; ++p) {
    Complex e = port_voltage(y, p) - eq.u_open(static_cast<Eigen::Index>(p));
    for (std::size_t q = 0; q < np; ++q)
      e -= eq.z(static_cast<Eigen::Index>(p), static_cast<Eigen::Index>(q)) * inj[q];
    r[2 * p] = e.real();
    r[2 * p + 1] = e.imag();
  }
}

std::vector<std::vector<int>> RmsModel::jacobian_pattern() const {
  std::vector<std::vector<int>> rows(n_);
  auto dep = [&](int row, int col) { rows[col].push_back(row); };
  const int np = static_cast<int>(ports_->size());
  auto port_cols = [](int p) { return std::array<int, 2>{2 * p, 2 * p + 1}; };
  // Every network row depends on every port voltage (the reduced Z couples them all) and on
  // every injection.
  std::vector<int> injection_cols;
  for (int p = 0; p < np; ++p)
    for (int v : port_cols(p)) injection_cols.push_back(v);
  for (std::size_t c = 0; c < converters_.size(); ++c) {
    const int o = converter_offset(c);
    for (int k : {kDelta, kId, kIq}) injection_cols.push_back(o + k);
  }
  for (std::size_t m = 0; m < s_->motors.size(); ++m) {
    const int o = motor_offset(m);
    const int nm = motor_vars(s_->motors[m]);
    for (int k = 0; k < nm; ++k) injection_cols.push_back(o + k);
  }
  for (int row = 0; row < 2 * np; ++row)
    for (int col : injection_cols) dep(row, col);
  for (std::size_t c = 0; c < converters_.size(); ++c) {
    const int o = converter_offset(c);
    const auto vp = port_cols(static_cast<int>(ports_->converter_port(c)));
    const bool dc = converters_[c]->dc_link.enabled;
    // U in the PLL frame: port voltage and δ.
    auto frame = [&](int row) {
      dep(row, vp[0]);
      dep(row, vp[1]);
      dep(row, o + kDelta);
    };
    frame(o + kDelta);
    dep(o + kDelta, o + kPllIntegrator);
    frame(o + kPllIntegrator);
    dep(o + kPllIntegrator, o + kPllIntegrator);
    for (int k : {kUdMeas, kUqMeas}) {
      frame(o + k);
      dep(o + k, o + k);
    }
    // The command: measured U and θ (filtered, or the frame's when unfiltered), the LVRT law,
    // the d reference from the DC PI.
    for (int k : {kDelay1D, kDelay1Q}) {
      frame(o + k);
      dep(o + k, o + kUdMeas);
      dep(o + k, o + kUqMeas);
      dep(o + k, o + k);
      if (dc) {
        dep(o + k, o + kUdc);
        dep(o + k, o + kDcIntegrator);
      }
    }
    for (auto [k, from] : {std::pair{kDelay2D, kDelay1D}, std::pair{kDelay2Q, kDelay1Q},
                           std::pair{kId, kDelay2D}, std::pair{kIq, kDelay2Q}}) {
      dep(o + k, o + from);
      dep(o + k, o + k);
    }
    if (dc) {
      frame(o + kUdc);  // P_c
      for (int k : {kId, kIq, kUdc, kDcIntegrator}) dep(o + kUdc, o + k);
      for (int k : {kUdc, kDcIntegrator}) dep(o + kDcIntegrator, o + k);
    }
  }
  for (std::size_t m = 0; m < s_->motors.size(); ++m) {
    const int o = motor_offset(m);
    const auto vp = port_cols(static_cast<int>(ports_->motor_port(m)));
    const int nm = motor_vars(s_->motors[m]);
    for (int row = o; row < o + nm; ++row) {
      dep(row, vp[0]);
      dep(row, vp[1]);
      for (int k = 0; k < nm; ++k) dep(row, o + k);
    }
  }
  for (auto& r : rows) {
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
  }
  return rows;
}

void RmsModel::roots(double t, const double* y, double* g) const {
  for (std::size_t c = 0; c < converters_.size(); ++c) {
    const GflConverterParams& cp = *converters_[c];
    const LvrtParams& lp = cp.lvrt;
    const LvrtLogic& lg = logic_[c];
    const ConverterView v = converter(c, y);
    double* gc = g + c * kConverterRoots;
    for (int k = 0; k < kConverterRoots; ++k) gc[k] = 1.0;
    if (cp.dc_link.enabled && cp.dc_link.chopper)
      gc[kRootChopper] = v.u_dc - cp.dc_link.chopper_u_on_pu;
    if (cp.dc_link.enabled) {
      // The DC PI's clamp: a kink in I_cd,ref and in the back-calculation.
      const double raw = dc_pi_unclamped(cp, v.u_dc, y[converter_offset(c) + kDcIntegrator]);
      gc[kRootDcClamp] = raw < 0.5 * cp.refs.i_max_pu ? raw : raw - cp.refs.i_max_pu;
    }
    if (lp.strategy == LvrtStrategy::kNone) continue;
    gc[kRootLvrtLevel] = v.u_meas - (lg.mode.lvrt_active ? lvrt_exit_level_pu(lp) : lp.u_low_pu);
    if (lp.strategy == LvrtStrategy::kDecoupled && lp.activation == DecoupledActivation::kTimer &&
        lg.mode.lvrt_active && !lg.mode.decoupled_active)
      gc[kRootDecoupledDue] = t - decoupled_due_s(lg, lp);
    if (lg.mode.decoupled_active && !lg.mode.lvrt_active)
      gc[kRootRelease] = std::fabs(v.theta_meas) - deg_to_rad(lp.release_theta_deg);
    if (lg.mode.lvrt_active) {
      const double demand = lp.k_q * (lp.u_low_pu - v.u_meas);
      gc[kRootSaturation] = demand - cp.refs.i_max_pu;
      const double iq = std::min(std::max(0.0, demand), cp.refs.i_max_pu);
      gc[kRootDLimit] =
          std::sqrt(std::max(0.0, cp.refs.i_max_pu * cp.refs.i_max_pu - iq * iq)) - v.i_d_ref;
      if (!std::isnan(lg.above_since_s))
        gc[kRootExitHold] = t - (lg.above_since_s + lp.exit_hold_s);
    }
  }
}

RootOutcome RmsModel::on_roots(double t, const double* /*y*/, const int* found) {
  std::string what;
  bool discrete = false;
  for (std::size_t c = 0; c < converters_.size(); ++c) {
    const GflConverterParams& cp = *converters_[c];
    LvrtLogic& lg = logic_[c];
    const int* f = found + c * kConverterRoots;
    for (int k : {kRootLvrtLevel, kRootDecoupledDue, kRootRelease, kRootExitHold})
      discrete = discrete || f[k] != 0;
    auto note = [&](const std::string& s) {
      what += (what.empty() ? "" : "; ") + fmt::format("{}: {}", cp.name, s);
    };
    if (f[kRootLvrtLevel] != 0) {
      if (!lg.mode.lvrt_active && f[kRootLvrtLevel] < 0) {
        enter_lvrt(lg, t);
        note("LVRT entry");
        if (cp.lvrt.strategy == LvrtStrategy::kDecoupled &&
            cp.lvrt.activation == DecoupledActivation::kTimer &&
            cp.lvrt.activation_delay_s == 0.0) {
          activate_decoupled(lg, cp.lvrt);
          note("decoupled compensation on");
        }
      } else if (lg.mode.lvrt_active && f[kRootLvrtLevel] > 0) {
        voltage_recovered(lg, cp.lvrt, t);
        note(lg.mode.lvrt_active ? "voltage recovered, exit hold started" : "LVRT exit");
      } else if (lg.mode.lvrt_active && f[kRootLvrtLevel] < 0) {
        // Only an exit hold keeps LVRT active above the exit level; without one this is the
        // voltage falling back through a level it had jumped across (nothing to report).
        if (!std::isnan(lg.above_since_s)) note("voltage sagged again during exit hold");
        voltage_sagged_again(lg);
      }
    }
    if (f[kRootDecoupledDue] != 0 && !lg.mode.decoupled_active) {
      activate_decoupled(lg, cp.lvrt);
      note("decoupled compensation on");
    }
    if (f[kRootRelease] < 0 && lg.mode.decoupled_active && !lg.mode.lvrt_active) {
      release_decoupled(lg);
      note("decoupled compensation released");
    }
    if (f[kRootSaturation] != 0)
      note(f[kRootSaturation] > 0 ? "q-axis current saturates at I_max"
                                  : "q-axis current leaves I_max");
    if (f[kRootDLimit] != 0)
      note(f[kRootDLimit] > 0 ? "d-axis current back at its reference"
                              : "d-axis current limited by I_max");
    if (f[kRootExitHold] != 0 && lg.mode.lvrt_active) {
      exit_lvrt(lg);
      note("LVRT exit");
    }
  }
  return {what, discrete};
}

std::string RmsModel::settle(double t, std::vector<double>& y, std::vector<double>& yp) {
  std::string what;
  for (int iter = 0;; ++iter) {
    make_consistent(t, y, yp);
    bool changed = false;
    for (std::size_t c = 0; c < converters_.size(); ++c) {
      const LvrtMode before = logic_[c].mode;
      const ConverterView v = converter(c, y.data());
      update_lvrt_logic(logic_[c], converters_[c]->lvrt, t, v.u_meas, v.theta_meas, clearing_s_);
      const LvrtMode& after = logic_[c].mode;
      if (after.lvrt_active != before.lvrt_active ||
          after.decoupled_active != before.decoupled_active) {
        changed = true;
        std::string s;
        if (after.lvrt_active != before.lvrt_active)
          s = after.lvrt_active ? "LVRT entry" : "LVRT exit";
        if (after.decoupled_active != before.decoupled_active)
          s += std::string(s.empty() ? "" : ", ") + (after.decoupled_active
                                                         ? "decoupled compensation on"
                                                         : "decoupled compensation released");
        what += (what.empty() ? "" : "; ") + converters_[c]->name + ": " + s;
      }
    }
    if (!changed) return what;
    if (iter > 20)
      throw NumericalError(t, describe(y.data()),
                           "the LVRT logic does not settle after the event: the ideal converter's "
                           "voltage jumps back and forth across U_low (give it a measurement "
                           "filter or an exit hysteresis)");
  }
}

void RmsModel::make_consistent(double t, std::vector<double>& y, std::vector<double>& yp) const {
  std::vector<int> alg;
  for (int i = 0; i < n_; ++i)
    if (diff_[i] == 0.0) alg.push_back(i);
  const auto na = static_cast<Eigen::Index>(alg.size());
  std::vector<double> zero(n_, 0.0), r(n_), rp(n_);
  auto f = [&](const std::vector<double>& yy, Eigen::VectorXd& out) {
    residual(t, yy.data(), zero.data(), r.data());
    out.resize(na);
    for (Eigen::Index a = 0; a < na; ++a) out(a) = r[alg[a]];
  };
  Eigen::VectorXd fa;
  f(y, fa);
  int it = 0;
  for (; it < 60 && fa.norm() > 1e-12; ++it) {
    Eigen::MatrixXd J(na, na);
    for (Eigen::Index b = 0; b < na; ++b) {
      std::vector<double> yb = y;
      const double h = 1e-8 * std::max(1.0, std::fabs(y[alg[b]]));
      yb[alg[b]] += h;
      Eigen::VectorXd fb;
      f(yb, fb);
      J.col(b) = (fb - fa) / h;
    }
    const Eigen::VectorXd dx = J.fullPivLu().solve(-fa);
    double lambda = 1.0;
    std::vector<double> yn;
    Eigen::VectorXd fn;
    for (int ls = 0; ls < 40; ++ls, lambda /= 2.0) {
      yn = y;
      for (Eigen::Index a = 0; a < na; ++a) yn[alg[a]] += lambda * dx(a);
      f(yn, fn);
      if (fn.norm() < fa.norm()) break;
    }
    if (!(fn.norm() < fa.norm())) break;
    y = yn;
    fa = fn;
  }
  if (!(fa.norm() <= 1e-8))
    throw NumericalError(t, describe(y.data()),
                         fmt::format("the algebraic (network and control) equations have no "
                                     "solution after the event (residual {:.3g}); an ideal "
                                     "converter with the decoupled law on a fault has no "
                                     "equilibrium in general (eq. 11): give it inner dynamics",
                                     fa.norm()));
  // y' of the differential variables: F is linear in y' with a diagonal coefficient.
  std::vector<double> ones(n_, 1.0);
  residual(t, y.data(), zero.data(), r.data());
  residual(t, y.data(), ones.data(), rp.data());
  yp.assign(n_, 0.0);
  for (int i = 0; i < n_; ++i)
    if (diff_[i] != 0.0) yp[i] = -r[i] / (rp[i] - r[i]);
}

std::string RmsModel::describe(const double* y) const {
  std::string out;
  for (std::size_t c = 0; c < converters_.size(); ++c) {
    const ConverterView v = converter(c, y);
    out += fmt::format(
        "{}converter {}: U_c = {:.4f} pu, delta_c = {:.2f} deg, theta_v = {:.2f} deg, "
        "I_cd = {:.4f}, I_cq = {:.4f}",
        out.empty() ? "" : "; ", converters_[c]->name, std::abs(v.v), rad_to_deg(v.delta),
        rad_to_deg(std::arg(v.v) - v.delta), v.i.d, v.i.q);
  }
  for (std::size_t m = 0; m < s_->motors.size(); ++m)
    out += fmt::format("; motor {}: slip = {:.4f}", s_->motors[m].name, y[motor_offset(m)]);
  return out;
}

}  // namespace ibrsim
