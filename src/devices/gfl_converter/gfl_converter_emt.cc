// The converter device's EMT face. Each step the PCC voltage (and, averaged model, the filter
// current) is Park-transformed at the PLL angle ω0·t + δ_c and the same control equations as the
// phasor face run: eq. (1) for the PLL on the instantaneous U_cq, the measurement lags, the
// LVRT law and its logic, an exact transport delay (a sample buffer), the current lag or the
// current PIs, the DC link.
#include <algorithm>
#include <array>
#include <cmath>

#include <fmt/format.h>

#include "core/error.h"
#include "devices/gfl_converter/gfl_converter.h"
#include "devices/gfl_converter/ideal_converter.h"
#include "network/emt_circuit.h"
#include "network/three_phase.h"

namespace ibrsim {

namespace {
// The ideal current source's terminal resistor (pu, system base): a current source feeding an
// inductive network under the trapezoidal rule rings at half the step frequency without
// damping, and the PLL, which sees the instantaneous voltage, feeds the ringing back; the
// converter adds the resistor's current, from the previous step's voltage, to its injection, so
// the resistor damps the ringing only (O(ω·h) on the fundamental).
constexpr double kDampingR = 20.0;
}  // namespace

namespace {

// 1 − e^{−dt/τ} (1 for τ = 0), through the cache c of the last dt.
double lag_coefficient(EmtLagCache& c, double dt, double tau_s) {
  if (dt != c.dt) {
    c.dt = dt;
    c.a = tau_s > 0.0 ? 1.0 - std::exp(-dt / tau_s) : 1.0;
  }
  return c.a;
}

// The DDSRF filters' coefficient, through the cache c of the last dt.
double ddsrf_coefficient(EmtLagCache& c, double dt, double f_hz) {
  if (dt != c.dt) {
    c.dt = dt;
    c.a = ddsrf_filter_coefficient(dt, f_hz);
  }
  return c.a;
}

// The largest inductance seen from the bus (pu·s, system base) over the topologies; faulted
// only, or all.
double max_inductance(const EmtAttachment& a, bool faulted_only) {
  double l = 0.0;
  for (const TopologyView& v : a.topologies)
    if (v.faulted || !faulted_only) l = std::max(l, v.th.z_pu.imag() / a.omega0_rad_s);
  return l;
}

}  // namespace

// The fast loop through the network inductance (docs/MODEL.md §7). The EMT PCC voltage holds
// L_th·k·dI/dt, which the phasor model drops; with the lags T_m (measurement) and T_i (current)
// in the path, U → I → L_th·k·dI/dt → U closes a loop with characteristic equation
// (1 + s·T_m)(1 + s·T_i) − D·s = 0, D = L_th·k·|dI/dU|, unstable unless T_m + T_i > D: the EMT
// model then oscillates (a ~300 Hz limit cycle of the LVRT law) at any step, and never
// converges to the phasor result. |dI/dU| is the LVRT law's slope at the equilibrium of each
// topology (K_q on its proportional branch, K_q·I_max/I_cd on the current circle, 0 saturated),
// and at least K_q (and a negative-sequence law's K2) in a faulted topology (the voltage crosses
// the law's band). Measured on
// Cases 1 and 2 and five variants: agreement with RMS exactly when T_m + T_i >= D; required here
// with a 25 % margin.
void GflConverter::emt_validate(const EmtAttachment& a) const {
  const LvrtParams& l = p_.lvrt;
  const ConverterDynamics& d = p_.dynamics;
  const double w0 = a.omega0_rad_s;
  if (l.strategy != LvrtStrategy::kNone) {
    const double i_max = p_.refs.i_max_pu;
    double slope_l = 0.0;  // max over the topologies of L_th·|dI/dU| (pu·s per pu)
    IdealConverter ic{{}, k_, p_.refs, l};
    ic.lvrt.strategy = LvrtStrategy::kTraditional;
    for (const TopologyView& v : a.topologies) {
      const double lth = v.th.z_pu.imag() / w0;
      if (lth <= 0.0) continue;
      // A negative-sequence law closes the same loop in the negative sequence (U2 → I2 = K2·U2 →
      // L_th·k·dI2/dt → U2, Z2 = Z1 in a static network) on an unbalanced fault.
      const double k2 =
          l.negative_sequence.law != NegativeSequenceLaw::kNone ? l.negative_sequence.k2 : 0.0;
      double slope = v.faulted ? std::max(l.k_q, k2) : 0.0;
      ic.th = v.th;
      const auto pts = equilibria_at_delta(ic, delta0_);
      if (!pts.empty()) {
        const EquilibriumPoint& e =
            nearest_by_voltage(pts, std::abs(v.th.u_pu + v.th.z_pu * operating_injection()));
        const double demand = l.k_q * (l.u_low_pu - e.u_pu);
        if (e.u_pu < l.u_low_pu && demand < i_max) {
          const double iq = demand, id_circle = std::sqrt(std::max(0.0, i_max * i_max - iq * iq));
          const bool on_circle = id_circle < p_.refs.i_d_ref_pu;
          slope = std::max(slope, on_circle && id_circle > 0.0 ? l.k_q * i_max / id_circle : l.k_q);
        }
      }
      slope_l = std::max(slope_l, lth * slope);
    }
    const double loop_s = slope_l * k_;
    const double lags_s = d.measurement_tau_s + (p_.emt_ideal_current_source
                                                     ? d.current_tau_s
                                                     : std::max(d.current_tau_s, 20.0 * a.step_s));
    if (lags_s < 1.25 * loop_s)
      throw InputError(
          {}, "converter." + name() + ".dynamics",
          fmt::format("the EMT {} converter with measurement_tau_s + current_tau_s = {:.3g} ms "
                      "has an unstable loop through the network inductance (L_th·k·dI/dU = "
                      "{:.3g} ms): it would oscillate at any step and never approach the phasor "
                      "result; give it measurement_tau_s + current_tau_s of at least {:.3g} ms "
                      "(docs/MODEL.md §7)",
                      p_.emt_ideal_current_source ? "ideal-current-source" : "averaged",
                      1e3 * lags_s, 1e3 * loop_s, 1e3 * 1.25 * loop_s));
  }
  // The PLL rotates the current at dδ/dt, which through L_th feeds back into U_cq: with the
  // forward-Euler PLL and the trapezoidal network, K_p·(h·U + 2·L_th·k·I_max) < 2 (measured on
  // Case 1 and a stiff grid, both converter models: conservative by 1.2 to 1.6 times). Without
  // the step term this is a property of the EMT model: refused here; the step term is a limit.
  const double loop = 2.0 * max_inductance(a, false) * k_ * p_.refs.i_max_pu;
  if (p_.pll.kp * loop >= 2.0)
    throw InputError(
        {}, "converter." + name() + ".pll.kp",
        fmt::format("K_p = {:.4g} rad/s/pu: the PLL's loop through the network inductance "
                    "(K_p·2·L_th·k·I_max = {:.3g} >= 2) is unstable in the EMT model; use at "
                    "most {:.4g}",
                    p_.pll.kp, p_.pll.kp * loop, 1.6 / loop));
}

std::vector<EmtStepLimit> GflConverter::emt_step_limits(const EmtAttachment& a) const {
  std::vector<EmtStepLimit> out;
  const ConverterDynamics& d = p_.dynamics;
  const double w0 = a.omega0_rad_s;
  // Every lag resolved by ten steps.
  for (const auto& [tau, what] :
       {std::pair{d.measurement_tau_s, "the measurement lag measurement_tau_s"},
        std::pair{d.current_tau_s, "the current lag current_tau_s"},
        std::pair{d.delay_s, "the transport delay delay_s"}})
    if (tau > 0.0) out.push_back({tau / 10.0, fmt::format("{} = {:.3g} ms", what, 1e3 * tau)});
  // The PLL's forward-Euler update, with its loop through the network (emt_validate), at
  // U <= 1.2 pu.
  const double slack = 2.0 / p_.pll.kp - 2.0 * max_inductance(a, false) * k_ * p_.refs.i_max_pu;
  if (p_.pll.kp > 0.0 && slack > 0.0)
    out.push_back({slack / 1.2, fmt::format("the PLL gain K_p = {:.4g}", p_.pll.kp)});
  // The DC-voltage PI is sampled once a step: a step's further delay in its loop, which must
  // leave the loop a phase margin (with no transport delay the continuous loop always has one).
  if (p_.dc_link.enabled) {
    const double margin = dc_loop_delay_margin_s(p_);
    if (std::isfinite(margin))
      out.push_back({margin, fmt::format("the DC-voltage loop, whose phase margin a delay of "
                                         "{:.3g} s uses up (H_dc = {:.3g} s, kp = {}, ki = {})",
                                         margin, p_.dc_link.energy_time_s(p_.s_mva), p_.dc_link.kp,
                                         p_.dc_link.ki)});
  }
  if (!p_.emt_ideal_current_source) {
    // The current PIs: 20 steps per T_i (the IMC tuning), and the one-step-late voltage
    // feed-forward, whose current error is about ω0²·h·T_i/X_f (at most 0.5).
    const double xf = p_.filter_z_pu.imag();
    if (d.current_tau_s > 0.0) {
      out.push_back({d.current_tau_s / 20.0, "the current PIs (20 steps per current_tau_s)"});
      out.push_back(
          {0.5 * xf / (w0 * w0 * d.current_tau_s),
           fmt::format("the current loop's feed-forward (ω0²·h·T_i/X_f ≤ 0.5, X_f = {})", xf)});
    } else {
      out.push_back(
          {std::sqrt(xf / (40.0 * w0 * w0)),
           fmt::format("the current loop's feed-forward (ω0²·h·20h/X_f ≤ 0.5, X_f = {})", xf)});
    }
  }
  return out;
}

void GflConverter::emt_attach(const EmtAttachment& a) {
  Emt& x = emt_;
  x = Emt{};
  x.circuit = a.circuit;
  for (int ph = 0; ph < 3; ++ph) x.node[ph] = a.node[ph];
  x.w0 = a.omega0_rad_s;
  x.h = a.step_s;
  EmtCircuit& c = *a.circuit;
  const Complex i_sys = operating_injection();
  x.dual = a.unbalanced || p_.lvrt.negative_sequence.law != NegativeSequenceLaw::kNone ||
           p_.pll.type == PllType::kDdsrf;
  if (p_.emt_ideal_current_source) {
    for (int ph = 0; ph < 3; ++ph) {
      const int el = c.add_resistor(x.node[ph], -1, kDampingR);
      c.set_initial_current(el, phase_value(v0_ / kDampingR, 0.0, ph));
    }
  } else if (!x.dual) {
    // A voltage source behind the filter (system base: Z_f·S_b/S_c).
    const Complex zf = p_.filter_z_pu / k_;
    const Complex e0 = v0_ + zf * i_sys;
    for (int ph = 0; ph < 3; ++ph) {
      x.source[ph] = c.add_controlled_source(x.node[ph], zf.real(), zf.imag() / x.w0,
                                             phase_value(e0, 0.0, ph));
      c.set_initial_current(x.source[ph], phase_value(i_sys, 0.0, ph));
    }
  }
  x.delta = delta0_;
  x.w0h = unit_phasor(x.w0 * x.h);
  x.frame.reset(x.w0, x.h, 0.0, delta0_);
  const Complex u_pll = v0_ * unit_phasor(-delta0_);
  x.u = u_pll;
  x.rot = unit_phasor(delta0_);
  x.ud_m = u_pll.real();
  x.uq_m = u_pll.imag();
  x.u_meas = std::hypot(x.ud_m, x.uq_m);
  x.theta_meas = std::atan2(x.uq_m, x.ud_m);
  x.id = i0_.d;
  x.iq = i0_.q;
  x.delay.assign(static_cast<std::size_t>(std::lround(p_.dynamics.delay_s / x.h)),
                 SequenceCommand{i0_, {}});
  if (!p_.emt_ideal_current_source) {
    // Steady state: L di/dt = 0, so the PI outputs are R·i (converter base).
    x.x_d = p_.filter_z_pu.real() * x.id;
    x.x_q = p_.filter_z_pu.real() * x.iq;
    x.e_dq = u_pll + p_.filter_z_pu * Complex(x.id, x.iq);
  }
  if (x.dual) emt_attach_dual(a, i_sys);
}

// The filter of the averaged model is three-wire under unbalance: a converter's phases share a
// neutral that is not grounded (and the phasor engines' converter is open in the zero
// sequence). Modelled as the three sources behind a coupled impedance whose zero-sequence
// resistance is kOpenZeroSequenceR (a neutral grounded through kOpenZeroSequenceR/3), so that
// no zero-sequence current flows; the positive and negative sequences see Z_f.
void GflConverter::emt_attach_dual(const EmtAttachment& a, Complex i_sys) {
  constexpr double kOpenZeroSequenceR = 1e4;  // pu, system base
  Emt& x = emt_;
  x.f_ddsrf = ddsrf_filter_hz_in_force(p_.pll, x.w0 / (2.0 * kPi));
  x.ns_rot = negative_sequence_rotation(p_.lvrt.negative_sequence);
  const Complex u_pll = v0_ * unit_phasor(-delta0_);
  x.vd = {u_pll, {}};
  x.cd = {Complex(i0_.d, i0_.q), {}};
  x.u_p = u_pll;
  if (p_.emt_ideal_current_source) return;
  // The positive frame's integrator holds the whole steady drop (R + jωL)·I (no decoupling).
  const Complex x_p = p_.filter_z_pu * Complex(i0_.d, i0_.q);
  x.x_d = x_p.real();
  x.x_q = x_p.imag();
  const Complex zf = p_.filter_z_pu / k_;
  const double r0 = zf.real() + kOpenZeroSequenceR;
  EmtCircuit::Matrix3 r{}, l{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      r[i][j] = i == j ? (r0 + 2.0 * zf.real()) / 3.0 : (r0 - zf.real()) / 3.0;
      l[i][j] = i == j ? zf.imag() / x.w0 : 0.0;
    }
  const Complex e0 = v0_ + zf * i_sys;
  std::array<double, 3> e_abc{}, i_abc{};
  for (int ph = 0; ph < 3; ++ph) {
    e_abc[ph] = phase_value(e0, 0.0, ph);
    i_abc[ph] = phase_value(i_sys, 0.0, ph);
  }
  EmtCircuit& c = *a.circuit;
  x.filter = c.add_coupled_source({x.node[0], x.node[1], x.node[2]}, r, l, e_abc);
  c.set_coupled_initial_currents(x.filter, i_abc);
}

namespace {
// p·rot + conj(n·rot), written out in real arithmetic (the same operations as the complex
// products, in the same order: the same value, without their NaN branches). Written at each
// use: a member function returning it stayed a call, its complex argument and result passed
// through the stack (a store-forwarding stall, ~8 % of the unbalanced step).
inline Complex two_sequence_vector(Complex p, Complex n, Complex rot) {
  const double pr = p.real() * rot.real() - p.imag() * rot.imag();
  const double pi = p.real() * rot.imag() + p.imag() * rot.real();
  const double nr = n.real() * rot.real() - n.imag() * rot.imag();
  const double ni = n.real() * rot.imag() + n.imag() * rot.real();
  return {pr + nr, pi - ni};
}
}  // namespace

void GflConverter::emt_before_step(double t_next) {
  Emt& x = emt_;
  EmtCircuit& c = *x.circuit;
  // The PLL frame at the step's end: the converter's voltage or current there, and the frame
  // the next sample is taken in (δ_c does not change until then).
  const Complex rot = x.frame.advance(t_next, x.delta);
  if (x.dual) {
    const Complex sv = p_.emt_ideal_current_source
                           ? two_sequence_vector(Complex(x.id, x.iq), x.i2, rot)
                           : two_sequence_vector(x.e_dq, x.e_n, rot);
    std::array<double, 3> abc{};
    for (int ph = 0; ph < 3; ++ph) abc[ph] = std::real(sv * kPhaseShift[ph]);
    if (!p_.emt_ideal_current_source) {
      c.set_coupled_source_voltages(x.filter, abc);
      return;
    }
    for (int ph = 0; ph < 3; ++ph)
      c.add_injection(x.node[ph], k_ * abc[ph] + c.voltage(x.node[ph]) / kDampingR);
    return;
  }
  if (!p_.emt_ideal_current_source) {
    double e_abc[3];
    phase_values_rot(x.e_dq, rot, e_abc);
    for (int ph = 0; ph < 3; ++ph) c.set_source_voltage(x.source[ph], e_abc[ph]);
    return;
  }
  double i_abc[3];
  phase_values_rot(Complex(x.id, x.iq), rot, i_abc);
  for (int ph = 0; ph < 3; ++ph)
    c.add_injection(x.node[ph], k_ * i_abc[ph] + c.voltage(x.node[ph]) / kDampingR);
}

void GflConverter::emt_measure(double dt) {
  Emt& x = emt_;
  const EmtCircuit& c = *x.circuit;
  double vabc[3];
  for (int ph = 0; ph < 3; ++ph) vabc[ph] = c.voltage(x.node[ph]);
  // The frame of this sample: the one the last step was set up in (at the start, t = 0).
  x.rot = x.frame.rot();
  x.u = park_rot(vabc, x.rot);
  x.omega = p_.pll.kp * x.u.imag() + x.xi;
  if (x.dual) {
    emt_measure_dual(dt);
    return;
  }
  // Measurement lags (exact first-order update over dt).
  const double am = lag_coefficient(x.lag_m, dt, p_.dynamics.measurement_tau_s);
  x.ud_m += am * (x.u.real() - x.ud_m);
  x.uq_m += am * (x.u.imag() - x.uq_m);
  x.u_meas = std::sqrt(x.ud_m * x.ud_m + x.uq_m * x.uq_m);  // pu: no overflow to guard against
  x.theta_meas = std::atan2(x.uq_m, x.ud_m);
}

// The DDSRF decoupling of the PCC voltage; the DDSRF-PLL on the positive sequence's U_q; the
// measurement lags on the positive sequence (the laws' |U1| and θ_v, SPEC.md §2b) and on the
// negative sequence (the law's U2).
void GflConverter::emt_measure_dual(double dt) {
  Emt& x = emt_;
  const DdsrfSequences d = ddsrf_decouple(x.vd, x.u * x.rot, x.rot);
  ddsrf_filter_by(x.vd, d, ddsrf_coefficient(x.lag_f, dt, x.f_ddsrf));
  x.u_p = d.p;
  x.u_n = d.n;
  if (p_.pll.type == PllType::kDdsrf) x.omega = p_.pll.kp * x.u_p.imag() + x.xi;
  const double am = lag_coefficient(x.lag_m, dt, p_.dynamics.measurement_tau_s);
  x.ud_m += am * (x.u_p.real() - x.ud_m);
  x.uq_m += am * (x.u_p.imag() - x.uq_m);
  x.un_m += am * (x.u_n - x.un_m);
  x.u_meas = std::sqrt(x.ud_m * x.ud_m + x.uq_m * x.uq_m);
  x.theta_meas = std::atan2(x.uq_m, x.ud_m);
}

// The averaged model's dual-sequence current control: a PI in the positive frame (θ) and one in
// the negative frame (−θ) on the sampled current's error (a resonant controller at ±ω in the
// stationary frame; each sequence's envelope the lag T_i), the PCC voltage fed forward whole
// (each sequence in its frame); the fast current limit on the predicted phase currents. The
// DDSRF of the current gives the I1, I2 of the channels only. Returns the power at the
// converter's terminal (converter pu), instantaneous: its 2ω ripple under unbalance drives the
// DC link.
double GflConverter::emt_advance_averaged_dual(double dt, const SequenceCommand& cmd) {
  Emt& x = emt_;
  const EmtCircuit& c = *x.circuit;
  double iabc[3];
  for (int ph = 0; ph < 3; ++ph) iabc[ph] = c.coupled_current(x.filter, ph) / k_;
  const Complex i_s = space_vector(iabc);
  const DdsrfSequences di = ddsrf_decouple(x.cd, i_s, x.rot);
  ddsrf_filter_by(x.cd, di, ddsrf_coefficient(x.lag_f, dt, x.f_ddsrf));
  x.id = di.p.real();
  x.iq = di.p.imag();
  x.i2 = di.n;
  const double l = p_.filter_z_pu.imag() / x.w0, r = p_.filter_z_pu.real();
  const double ti = std::max(p_.dynamics.current_tau_s, 20.0 * x.h);
  // The error in the stationary frame, whole: the proportional part acts on it at once, each
  // frame's integrator takes it rotated into its frame (the other sequence turning at 2ω there,
  // which the integrator averages): a resonant controller at ±ω, without the sequences'
  // estimates in the loop (docs/MODEL.md §16). The complex integral gain (R + jωL)/T_i gives
  // either sequence's envelope the lag T_i (dT/ds = −T_i at s = ±jω). K_p = α·L/T_i places the
  // third pole, the stationary frame's DC (a fault's offset, which the resonant part does not
  // see), at −c/T_i: α = (c³ + (c + 2)·w²)/(c² + w²), w = ω0·T_i (R neglected). c = 1/4: DC
  // offsets leave with 4·T_i; α = 2 (c = 0) would leave them to the filter's L/R (forever at
  // R = 0), c = 1 overshoots the envelope (phases 1.024·I_max on a line-to-line fault).
  constexpr double kDcPole = 0.25;  // c
  const double w = x.w0 + x.omega;
  const double w2 = x.w0 * x.w0 * ti * ti;
  const double alpha =
      (kDcPole * kDcPole * kDcPole + (kDcPole + 2.0) * w2) / (kDcPole * kDcPole + w2);
  const double kp = alpha * l / ti;
  const Complex ki = Complex(r, w * l) / ti;
  const Complex i_ref = Complex(cmd.i1.d, cmd.i1.q) * x.rot + std::conj(cmd.i2 * x.rot);
  const Complex err_s = i_ref - i_s;
  const Complex err_p = err_s * std::conj(x.rot), err_n = std::conj(err_s * x.rot);
  const Complex n_ff = x.vd.n_bar, p_ff = x.u - std::conj(n_ff) * std::conj(x.rot * x.rot);
  Complex e_p = p_ff + kp * err_p + Complex(x.x_d, x.x_q);
  Complex e_n = n_ff + x.x_n;
  // The fast current limit (as in emt_advance) on the predicted phase currents' instantaneous
  // values, which under unbalance the space vector's magnitude overstates.
  constexpr double kFastLimit = 1.1;
  {
    const double g = 2.0 * l / x.h;
    const Complex rot_now = x.rot, rot_next = x.rot * x.w0h * small_turn(dt * x.omega);
    const Complex u_s = x.u * rot_now;
    const Complex a =
        (g - r) * i_s + two_sequence_vector(x.e_dq, x.e_n, rot_now) - u_s * (1.0 + x.w0h);
    const Complex e_next = e_p * rot_next + std::conj(e_n * rot_next);
    Complex i_pred = (a + e_next) / (g + r);
    double peak = 0.0;
    for (int ph = 0; ph < 3; ++ph)
      peak = std::max(peak, std::fabs(std::real(i_pred * kPhaseShift[ph])));
    const double i_lim = kFastLimit * p_.refs.i_max_pu;
    x.limiting = peak > i_lim;
    if (x.limiting) {
      i_pred *= i_lim / peak;
      e_p = (i_pred * (g + r) - a - std::conj(e_n * rot_next)) / rot_next;
    }
  }
  const double e_max = p_.modulation_max_pu * x.udc;
  // The largest phase voltage's bound (the modulation limit's: with a DC link only).
  const double e_peak = p_.dc_link.enabled ? std::abs(e_p) + std::abs(e_n) : 0.0;
  if (p_.dc_link.enabled && e_peak > e_max) {
    e_p *= e_max / e_peak;
    e_n *= e_max / e_peak;
  } else if (!x.limiting) {
    const Complex dx_p = dt * ki * err_p;
    x.x_d += dx_p.real();
    x.x_q += dx_p.imag();
    x.x_n += dt * ki * err_n;
  }
  x.e_dq = e_p;
  x.e_n = e_n;
  return std::real(two_sequence_vector(x.e_dq, x.e_n, x.rot) * std::conj(i_s));
}

void GflConverter::emt_advance(double dt) {
  Emt& x = emt_;
  const EmtCircuit& c = *x.circuit;
  const ConverterDynamics& d = p_.dynamics;
  const double id_ref = gfl_d_reference(p_, x.udc, x.xdc);
  SequenceCommand cmd{gfl_current_command(p_, x.u_meas, x.theta_meas, logic_.mode, id_ref), {}};
  if (x.dual) {
    // The negative-sequence law on the measured U2 and the phase-current limit (SPEC.md §2b).
    const NegativeSequenceParams& ns = p_.lvrt.negative_sequence;
    const SequenceCurrents lim =
        limit_phase_currents(ns, Complex(cmd.i1.d, cmd.i1.q),
                             negative_sequence_command(ns, x.un_m, x.ns_rot), p_.refs.i_max_pu);
    cmd = {{lim.i1.real(), lim.i1.imag()}, lim.i2};
  }
  if (!x.delay.empty()) {
    x.delay.push_back(cmd);
    cmd = x.delay.front();
    x.delay.pop_front();
  }
  const Complex u = x.u;
  double p_c;  // converter pu, at the converter's terminal (the DC link's power)
  if (p_.emt_ideal_current_source) {
    const double ai = lag_coefficient(x.lag_i, dt, d.current_tau_s);
    x.id += ai * (cmd.i1.d - x.id);
    x.iq += ai * (cmd.i1.q - x.iq);
    if (x.dual) {
      x.i2 += ai * (cmd.i2 - x.i2);
      p_c = std::real(
          u * x.rot *
          std::conj(two_sequence_vector(Complex(x.id, x.iq), x.i2, x.rot)));  // instantaneous
    } else {
      p_c = u.real() * x.id + u.imag() * x.iq;  // eq. (5)
    }
  } else if (x.dual) {
    p_c = emt_advance_averaged_dual(dt, cmd);
  } else {
    // Measured filter current (converter base) in the PLL frame.
    double iabc[3];
    for (int ph = 0; ph < 3; ++ph) iabc[ph] = c.current(x.source[ph]) / k_;
    const Complex i = park_rot(iabc, x.rot);
    x.id = i.real();
    x.iq = i.imag();
    // dq current PIs with feed-forward of U_c and cross-decoupling, tuned by internal-model
    // control so that the closed loop is the first-order lag T_i of the phasor face:
    // K_p = L/T_i, K_i = R/T_i (L = X_f/ω0).
    const double l = p_.filter_z_pu.imag() / x.w0, r = p_.filter_z_pu.real();
    const double ti = std::max(d.current_tau_s, 20.0 * x.h);
    const double kp = l / ti, ki = r / ti;
    const double wl = (x.w0 + x.omega) * l;
    const Complex err{cmd.i1.d - x.id, cmd.i1.q - x.iq};
    Complex e{u.real() + kp * err.real() + x.x_d - wl * x.iq,
              u.imag() + kp * err.imag() + x.x_q + wl * x.id};
    // Fast current limit, as a converter's peak-current control does: the filter current of the
    // next step is predicted from the filter's trapezoidal companion model with the present
    // current, converter voltage and PCC voltage (turned on by ω0·h); when its magnitude would
    // exceed kFastLimit·I_max, the converter voltage is set to put it on that circle (same
    // direction), and the PIs' integrators hold. Above the law's own I_max, it acts on
    // excursions only (at 1.0·I_max it would engage on the law's current circle).
    constexpr double kFastLimit = 1.1;
    {
      const double g = 2.0 * l / x.h;
      // The frame at the next step: turned by ω0·h and by the PLL's dt·ω (a small angle: its
      // series to the fourth order is exact to 1e-12 below 0.01 rad).
      const double a_pll = dt * x.omega;
      const Complex turn =
          std::fabs(a_pll) < 1e-2
              ? Complex(1.0 - a_pll * a_pll / 2.0 + a_pll * a_pll * a_pll * a_pll / 24.0,
                        a_pll - a_pll * a_pll * a_pll / 6.0)
              : unit_phasor(a_pll);
      const Complex rot_now = x.rot, rot_next = x.rot * x.w0h * turn;
      const Complex i_s = Complex(x.id, x.iq) * rot_now, u_s = u * rot_now;
      const Complex a = (g - r) * i_s + x.e_dq * rot_now - u_s * (1.0 + x.w0h);
      Complex i_pred = (a + e * rot_next) / (g + r);  // stationary frame, converter base
      const double i_lim = kFastLimit * p_.refs.i_max_pu;
      x.limiting = std::norm(i_pred) > i_lim * i_lim;
      if (x.limiting) {
        i_pred *= i_lim / std::abs(i_pred);
        e = (i_pred * (g + r) - a) / rot_next;
      }
    }
    // The modulation limit comes from the DC-link voltage; without a DC model the DC source is
    // ideal and the converter voltage unlimited, as in the phasor face.
    const double e_max = p_.modulation_max_pu * x.udc;
    if (p_.dc_link.enabled && std::abs(e) > e_max) {
      e *= e_max / std::abs(e);  // modulation limit; the integrators hold
    } else if (!x.limiting) {
      x.x_d += dt * ki * err.real();
      x.x_q += dt * ki * err.imag();
    }
    x.e_dq = e;
    p_c = e.real() * x.id + e.imag() * x.iq;  // at the converter terminal (lossless)
  }
  if (p_.dc_link.enabled) {
    const double hdc = p_.dc_link.energy_time_s(p_.s_mva);
    x.udc += dt * (p_in_ - p_c - dc_chopper_power(p_.dc_link, x.udc)) / (2.0 * hdc * x.udc);
    x.xdc += dt * dc_pi_integrator_rate(p_, x.udc, x.xdc, logic_.mode.lvrt_active);
  }
  // PLL, eq. (1), forward Euler at the EMT step (the DDSRF-PLL on the positive sequence's U_q).
  const double uq = x.dual && p_.pll.type == PllType::kDdsrf ? x.u_p.imag() : u.imag();
  x.delta += dt * x.omega;
  x.xi += dt * p_.pll.ki * uq;
}

GflConverter::Signals GflConverter::emt_signals() const {
  const Emt& x = emt_;
  Signals s;
  s.delta = x.delta;
  s.rot = x.rot;  // (the frame at the last sample, e^{j(ω0·t + δ_c)}: not used by this face)
  s.u_pll = x.u;
  s.omega = x.omega;
  s.u_meas = x.u_meas;
  s.theta_meas = x.theta_meas;
  s.i = {x.id, x.iq};
  if (p_.dc_link.enabled) {
    s.u_dc = x.udc;
    s.x_dc = x.xdc;
  }
  s.i_d_ref = gfl_d_reference(p_, s.u_dc, s.x_dc);
  return s;
}

void GflConverter::emt_guards(double t, double* g) const {
  guard_values(t, emt_signals(), g, /*kinks=*/false);
}

std::string GflConverter::emt_settle(double t) {
  return settle(t, emt_signals());
}

void GflConverter::emt_outputs(double /*t*/, double* out, bool metered_only) const {
  outputs(emt_signals(), out, metered_only);
}

std::string GflConverter::emt_describe() const {
  return describe(emt_signals());
}

bool GflConverter::emt_bus_currents(double i_abc[3]) const {
  const Emt& x = emt_;
  if (x.dual && !p_.emt_ideal_current_source) {
    for (int ph = 0; ph < 3; ++ph) i_abc[ph] = x.circuit->coupled_current(x.filter, ph);
    return true;
  }
  if (x.dual) {
    const Complex sv = k_ * two_sequence_vector(Complex(x.id, x.iq), x.i2,
                                                unit_phasor(x.w0 * x.circuit->t() + x.delta));
    for (int ph = 0; ph < 3; ++ph) i_abc[ph] = std::real(sv * kPhaseShift[ph]);
    return true;
  }
  phase_values(k_ * Complex(x.id, x.iq), x.w0 * x.circuit->t() + x.delta, i_abc);
  return true;
}

std::string GflConverter::emt_check() const {
  const Emt& x = emt_;
  const std::pair<const char*, double> states[] = {
      {"delta_c (rad)", x.delta},
      {"PLL integrator (rad/s)", x.xi},
      {"U_cd,m (pu)", x.ud_m},
      {"U_cq,m (pu)", x.uq_m},
      {"I_cd (pu)", x.id},
      {"I_cq (pu)", x.iq},
      {"u_dc (pu)", x.udc},
      {"DC-PI integrator", x.xdc},
      {"e_d (pu)", x.e_dq.real()},
      {"e_q (pu)", x.e_dq.imag()},
      {"|I_2| (pu)", std::abs(x.i2)},
      {"|e_2| (pu)", std::abs(x.e_n)},
      {"negative-sequence PI integrator", std::abs(x.x_n)}};
  // A non-finite state makes the sum non-finite: one test per step, the culprit on failure.
  double sum = 0.0;
  for (const auto& st : states) sum += st.second;
  if (!std::isfinite(sum))
    for (const auto& [what, v] : states)
      if (!std::isfinite(v)) return fmt::format("converter {}: {} = {}", name(), what, v);
  // Beyond these the state has diverged: no converter survives them, and no model of one is
  // valid there.
  constexpr double kMaxVoltagePu = 100.0, kMaxCurrentPu = 100.0;
  const double i_bound = kMaxCurrentPu * p_.refs.i_max_pu;
  if (std::norm(x.u) > kMaxVoltagePu * kMaxVoltagePu)
    return fmt::format("converter {}: |U_c| = {:.4g} pu", name(), std::abs(x.u));
  if (x.id * x.id + x.iq * x.iq + std::norm(x.i2) > i_bound * i_bound)
    return fmt::format("converter {}: |I_c| = {:.4g} pu (I_max = {} pu)", name(),
                       std::hypot(x.id, x.iq), p_.refs.i_max_pu);
  if (p_.dc_link.enabled && (x.udc <= 0.0 || x.udc > kMaxVoltagePu))
    return fmt::format("converter {}: u_dc = {:.4g} pu", name(), x.udc);
  return "";
}

}  // namespace ibrsim
