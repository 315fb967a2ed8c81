#include "control/pll.h"

#include <cmath>

namespace ibrsim {

std::string to_string(PllType t) {
  return t == PllType::kSrf ? "srf" : "ddsrf";
}

double ddsrf_filter_hz_in_force(const PllParams& p, double f0_hz) {
  return p.ddsrf_filter_hz > 0.0 ? p.ddsrf_filter_hz : f0_hz / std::sqrt(2.0);
}

PllPoles pll_poles_stiff_grid(const PllParams& p, double u_pu) {
  const double b = p.kp * u_pu, c = p.ki * u_pu;
  const Complex disc = std::sqrt(Complex(b * b - 4.0 * c, 0.0));
  return {(-b + disc) / 2.0, (-b - disc) / 2.0};
}

}  // namespace ibrsim
