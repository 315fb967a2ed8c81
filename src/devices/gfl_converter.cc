#include "devices/gfl_converter.h"

#include <algorithm>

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

}  // namespace ibrsim
