// Per-unit bases (SPEC.md §1). Network impedances are on the system base S_b, U_b; converter
// currents and gains are on the converter's own rating S_c. Voltages are the same pu on both.
#pragma once

#include "core/complex.h"

namespace ibrsim {

struct SystemBase {
  double s_base_mva = 100.0;
  double u_base_kv = 230.0;  // line-to-line
  double f_hz = 60.0;

  double z_base_ohm() const { return u_base_kv * u_base_kv / s_base_mva; }
  double omega0_rad_s() const { return 2.0 * kPi * f_hz; }
  // Z_pu = Z_Ω · S_b / U_b².
  Complex ohm_to_pu(Complex z_ohm) const { return z_ohm / z_base_ohm(); }
};

// Ratio k = S_c / S_b: a converter current i (converter pu) is k·i in system pu.
inline double converter_to_system(double s_converter_mva, const SystemBase& base) {
  return s_converter_mva / base.s_base_mva;
}

}  // namespace ibrsim
