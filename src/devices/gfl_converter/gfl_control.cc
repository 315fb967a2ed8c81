#include "devices/gfl_converter/gfl_control.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ibrsim {

double dc_pi_unclamped(const GflConverterParams& c, double u_dc_pu, double x_dc) {
  return c.refs.i_d_ref_pu + c.dc_link.kp * (u_dc_pu - 1.0) + x_dc;
}

double gfl_d_reference(const GflConverterParams& c, double u_dc_pu, double x_dc) {
  if (!c.dc_link.enabled) return c.refs.i_d_ref_pu;
  return std::clamp(dc_pi_unclamped(c, u_dc_pu, x_dc), 0.0, c.refs.i_max_pu);
}

double dc_pi_integrator_rate(const GflConverterParams& c, double u_dc_pu, double x_dc,
                             bool lvrt_active) {
  if (!c.dc_link.enabled || lvrt_active) return 0.0;
  // Back-calculation: beyond the clamp the integrator is pulled back with time constant
  // kDcAntiWindupTau_s. Continuous in the state (a kink, not a jump), so it cannot chatter.
  constexpr double kDcAntiWindupTau_s = 0.05;
  const double raw = dc_pi_unclamped(c, u_dc_pu, x_dc);
  const double clamped = std::clamp(raw, 0.0, c.refs.i_max_pu);
  return c.dc_link.ki * (u_dc_pu - 1.0) + (clamped - raw) / kDcAntiWindupTau_s;
}

DqCurrent gfl_current_command(const GflConverterParams& c, double u_meas_pu, double theta_meas_rad,
                              LvrtMode mode, double i_d_ref_pu) {
  CurrentRefs r = c.refs;
  r.i_d_ref_pu = i_d_ref_pu;
  return converter_current(u_meas_pu, theta_meas_rad, mode, c.lvrt, r);
}

double dc_chopper_power(const DcLinkParams& d, double u_dc_pu) {
  if (!d.enabled || !d.chopper) return 0.0;
  return std::max(0.0, d.chopper_gain_pu * (u_dc_pu - d.chopper_u_on_pu));
}

namespace {
struct LoopMargin {
  double phase_deg, crossover_rad_s;
};
LoopMargin margin_at(const GflConverterParams& c, double h_dc) {
  const double kp = c.dc_link.kp, ki = c.dc_link.ki;
  if (kp == 0.0 && ki == 0.0) return {std::numeric_limits<double>::infinity(), 0.0};
  const double ti = c.dynamics.current_tau_s, td = c.dynamics.delay_s;
  // |L(jω)| falls monotonically: the crossover by bisection on log ω.
  auto gain = [&](double w) {
    return std::sqrt(kp * kp + ki * ki / (w * w)) /
           (2.0 * h_dc * w * std::sqrt(1.0 + w * w * ti * ti));
  };
  double lo = 1e-9, hi = 1e12;
  for (int i = 0; i < 200; ++i) {
    const double mid = std::sqrt(lo * hi);
    (gain(mid) > 1.0 ? lo : hi) = mid;
  }
  const double w = std::sqrt(lo * hi);
  const double phase = -kPi / 2.0 + std::atan2(-ki / w, kp) - w * td - std::atan(w * ti);
  return {rad_to_deg(kPi + phase), w};
}
}  // namespace

double dc_loop_phase_margin_deg(const GflConverterParams& c) {
  return margin_at(c, c.dc_link.energy_time_s(c.s_mva)).phase_deg;
}

double dc_loop_delay_margin_s(const GflConverterParams& c) {
  const LoopMargin m = margin_at(c, c.dc_link.energy_time_s(c.s_mva));
  if (!std::isfinite(m.phase_deg)) return std::numeric_limits<double>::infinity();
  return std::max(0.0, deg_to_rad(m.phase_deg) / m.crossover_rad_s);
}

double dc_link_min_energy_time_s(const GflConverterParams& c) {
  double lo = 1e-12, hi = 1e6;
  for (int i = 0; i < 200; ++i) {
    const double mid = std::sqrt(lo * hi);
    (margin_at(c, mid).phase_deg > 0.0 ? hi : lo) = mid;
  }
  return hi;
}

DqCurrent steady_current(const GflConverterParams& c, double u_pu) {
  // A dip measured against the pre-fault voltage is none in the steady state itself.
  const bool lvrt = c.lvrt.strategy != LvrtStrategy::kNone &&
                    c.lvrt.reference == LvrtReference::kNominal && u_pu < c.lvrt.u_low_pu;
  return gfl_current_command(c, u_pu, 0.0, {lvrt, false}, c.refs.i_d_ref_pu);
}

}  // namespace ibrsim
