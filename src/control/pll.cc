#include "control/pll.h"

namespace ibrsim {

PllPoles pll_poles_stiff_grid(const PllParams& p, double u_pu) {
  const double b = p.kp * u_pu, c = p.ki * u_pu;
  const Complex disc = std::sqrt(Complex(b * b - 4.0 * c, 0.0));
  return {(-b + disc) / 2.0, (-b - disc) / 2.0};
}

}  // namespace ibrsim
