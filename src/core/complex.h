// Complex-number helpers shared by every layer. Phasors are rms-magnitude complex numbers in
// per unit; the ideal grid source is the angle reference (SPEC.md §1).
#pragma once

#include <cmath>
#include <complex>
#include <numbers>

namespace ibrsim {

using Complex = std::complex<double>;

inline constexpr double kPi = std::numbers::pi;
inline constexpr Complex kJ{0.0, 1.0};

constexpr double deg_to_rad(double deg) {
  return deg * kPi / 180.0;
}
constexpr double rad_to_deg(double rad) {
  return rad * 180.0 / kPi;
}

// e^{j·angle_rad}.
inline Complex unit_phasor(double angle_rad) {
  return std::polar(1.0, angle_rad);
}

// Wraps an angle to (-π, π].
inline double wrap_pi(double angle_rad) {
  double a = std::remainder(angle_rad, 2.0 * kPi);
  if (a <= -kPi) a += 2.0 * kPi;
  return a;
}

// Wraps an angle in degrees to (-180, 180].
inline double wrap_180(double angle_deg) {
  return rad_to_deg(wrap_pi(deg_to_rad(angle_deg)));
}

}  // namespace ibrsim
