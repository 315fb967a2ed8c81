// Synchronous-reference-frame PLL, eq. (1):
//   ω_c = K_p·U_cq + x_i,   dx_i/dt = K_i·U_cq,   dδ_c/dt = ω_c
// with ω_c in rad/s relative to ω0 and U_cq the q-axis PCC voltage (pu) in the PLL frame
// U_cd + jU_cq = U_c·e^{-jδ_c} (SPEC.md §1). The block declares its derivatives; engines
// integrate them (DESIGN.md "models declare, engines integrate").
#pragma once

#include <complex>
#include <string>

#include "core/complex.h"

namespace ibrsim {

// kSrf: the SRF-PLL of eq. (1) on the PCC voltage's q-axis component. kDdsrf: the decoupled
// double synchronous reference frame PLL (Rodríguez et al., IEEE Trans. Power Electron. 22(2),
// 2007): the same loop on the positive-sequence U_q that a decoupling network and first-order
// filters at ddsrf_filter_hz separate from the negative sequence (no 2·f0 ripple under
// unbalance). The EMT engine models the difference; the phasor engines see the positive
// sequence either way.
enum class PllType { kSrf, kDdsrf };

std::string to_string(PllType t);

struct PllParams {
  double kp = 20.0;    // rad/s per pu
  double ki = 1000.0;  // rad/s² per pu
  PllType type = PllType::kSrf;
  double ddsrf_filter_hz = 0.0;  // the DDSRF filters' cut-off; 0: f0/√2 (the paper's choice)
};

// The DDSRF filters' cut-off in force: ddsrf_filter_hz, or f0/√2 when it is 0.
double ddsrf_filter_hz_in_force(const PllParams& p, double f0_hz);

struct PllState {
  double delta_rad = 0.0;         // δ_c, PLL angle relative to the grid source
  double integrator_rad_s = 0.0;  // x_i, the integral part of ω_c
};

struct PllDerivative {
  double d_delta = 0.0;       // dδ_c/dt = ω_c
  double d_integrator = 0.0;  // dx_i/dt = K_i·U_cq
};

// The PCC voltage in the PLL frame: U_cd + jU_cq = U_c·e^{-jδ_c}.
inline Complex to_pll_frame(Complex u_c, double delta_rad) {
  return u_c * unit_phasor(-delta_rad);
}
// θ_v = atan2(U_cq, U_cd): the angle by which the PCC voltage leads the PLL.
inline double theta_v_rad(Complex u_c, double delta_rad) {
  return std::arg(to_pll_frame(u_c, delta_rad));
}

// ω_c of eq. (1).
inline double pll_omega(const PllParams& p, const PllState& s, double u_cq) {
  return p.kp * u_cq + s.integrator_rad_s;
}

inline PllDerivative pll_derivative(const PllParams& p, const PllState& s, double u_cq) {
  return {pll_omega(p, s, u_cq), p.ki * u_cq};
}

// Small-signal poles of the PLL on a stiff bus of magnitude U: s² + K_p·U·s + K_i·U = 0.
struct PllPoles {
  Complex s1, s2;
};
PllPoles pll_poles_stiff_grid(const PllParams& p, double u_pu);

}  // namespace ibrsim
