// Synchronous-reference-frame PLL, eq. (1):
//   ω_c = K_p·U_cq + x_i,   dx_i/dt = K_i·U_cq,   dδ_c/dt = ω_c
// with ω_c in rad/s relative to ω0 and U_cq the q-axis PCC voltage (pu) in the PLL frame
// U_cd + jU_cq = U_c·e^{-jδ_c} (SPEC.md §1). The block declares its derivatives; engines
// integrate them (DESIGN.md "models declare, engines integrate").
#pragma once

#include <complex>

#include "core/complex.h"

namespace ibrsim {

struct PllParams {
  double kp = 20.0;    // rad/s per pu
  double ki = 1000.0;  // rad/s² per pu
};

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
