// The grid-following converter's parameters and control law (SPEC.md §3): one description, used
// by the analysis and by both faces of the converter device (gfl_converter.h). Currents and K_q
// are on the converter's rating s_mva; voltages in pu.
#pragma once

#include <cstddef>
#include <string>

#include "control/lvrt.h"
#include "control/pll.h"
#include "core/complex.h"

namespace ibrsim {

// Inner dynamics that make the ideal current source real; all zero = the ideal converter of
// eq. (13).
struct ConverterDynamics {
  double measurement_tau_s = 0.0;  // T_m: first-order filter on measured U and θ_v
  double current_tau_s = 0.0;      // T_i: first-order current response in the PLL frame
  double delay_s = 0.0;            // T_d: transport delay of the current command

  bool is_ideal() const {
    return measurement_tau_s == 0.0 && current_tau_s == 0.0 && delay_s == 0.0;
  }
};

// The DC link (SPEC.md §3, Case 3): capacitor energy ½·C·U_dc², source power P_in held at its
// pre-fault value, lossless converter:  2·H_dc·u_dc·du_dc/dt = p_in − p_c − p_chopper  (converter
// pu, H_dc = ½·C·U_dc,n²/S_c). In normal operation a PI on u_dc sets I_cd,ref:
//   I_cd,ref = clamp(I_cd,ref0 + K_p·(u_dc − 1) + x,  0, I_max),  dx/dt = K_i·(u_dc − 1).
// An optional chopper dissipates p_chopper = gain·(u_dc − u_on) above u_on.
struct DcLinkParams {
  bool enabled = false;
  double u_dc_kv = 640.0;  // nominal U_dc (Table III: 640 kV)
  double c_uf = 20.0;      // capacitance
  double kp = 2.0;         // converter pu current per pu voltage
  double ki = 20.0;        // per second
  bool chopper = false;
  double chopper_u_on_pu = 1.1;
  double chopper_gain_pu = 20.0;  // converter pu power per pu voltage above u_on

  // H_dc = ½·C·U_dc² / S_c in seconds.
  double energy_time_s(double s_mva) const {
    return 0.5 * c_uf * 1e-6 * u_dc_kv * u_dc_kv * 1e6 / (s_mva * 1e6);
  }
};

struct GflConverterParams {
  std::string name;
  std::size_t bus = 0;
  double s_mva = 100.0;  // S_c
  CurrentRefs refs;
  PllParams pll;
  LvrtParams lvrt;
  ConverterDynamics dynamics;
  DcLinkParams dc_link;
  // EMT engine: the averaged converter is a voltage source behind filter_z_pu (converter base)
  // with dq current PIs tuned so the closed loop is the current lag T_i; or, with
  // emt_ideal_current_source, the current command injected directly (the analytic model).
  Complex filter_z_pu{0.003, 0.15};
  bool emt_ideal_current_source = false;
  double modulation_max_pu = 1.25;  // |e| <= this · u_dc (converter voltage, pu)
};

// The DC-voltage PI before its clamp: I_cd,ref0 + K_p·(u_dc − 1) + x.
double dc_pi_unclamped(const GflConverterParams& c, double u_dc_pu, double x_dc);

// I_cd,ref: the fixed reference, or the DC-voltage PI output when a DC link is modelled.
double gfl_d_reference(const GflConverterParams& c, double u_dc_pu, double x_dc);

// dx/dt of the DC-voltage PI, with anti-windup: the integrator holds while LVRT is active (the PI
// sets I_cd,ref in normal operation; during LVRT the law limits I_cd), and beyond its clamp it is
// pulled back (back-calculation, 0.05 s).
double dc_pi_integrator_rate(const GflConverterParams& c, double u_dc_pu, double x_dc,
                             bool lvrt_active);

// The current command (PLL frame, converter base) for measured U, θ_v, the LVRT mode and the
// d-axis reference in force — the control law every engine uses.
DqCurrent gfl_current_command(const GflConverterParams& c, double u_meas_pu, double theta_meas_rad,
                              LvrtMode mode, double i_d_ref_pu);

// Power dissipated by the chopper (converter pu).
double dc_chopper_power(const DcLinkParams& d, double u_dc_pu);

// The phase margin (degrees) of the DC-voltage loop, linearised at u_dc = 1 and U_c = 1 pu:
//   L(s) = (K_p + K_i/s)·e^{−s·T_d} / (2·H_dc·s·(1 + s·T_i)),
// the DC PI setting I_cd,ref through the transport delay and the current lag into the
// capacitor's energy balance. Positive: stable. +infinity when the PI has no gain (no loop).
double dc_loop_phase_margin_deg(const GflConverterParams& c);
// The delay margin (s) of that loop: the further transport delay that takes its phase margin to
// zero (the crossover does not move with a delay). +infinity when there is no loop.
double dc_loop_delay_margin_s(const GflConverterParams& c);
// The smallest energy time H_dc (s) with a positive phase margin, the other values kept.
double dc_link_min_energy_time_s(const GflConverterParams& c);

// The static current of a converter at |V| = u with θ_v = 0 (the law below U_low, the
// references above — always the references when the dip is measured against the pre-fault
// voltage; the d reference of a DC link at its nominal voltage).
DqCurrent steady_current(const GflConverterParams& c, double u_pu);

}  // namespace ibrsim
