// Low-voltage ride-through curves: a unit must stay connected while the PCC voltage stays above
// the curve; times from the fault start. Sources (public summaries, ../shared/data/grid-codes.md):
//  - gbt19963:     GB/T 19963.1-2021 (wind farms, China): 0.20 pu for 0–0.625 s, then linear to
//                  0.90 pu at 2.0 s.
//  - prc024:       NERC PRC-024-2, low-voltage no-trip zone: below 0.45 pu for at most 0.15 s,
//                  below 0.65 pu for 0.30 s, below 0.75 pu for 2.0 s, below 0.90 pu for 3.0 s.
//  - ieee1547-cat2: IEEE 1547-2018 Category II, mandatory ride-through: 0.30 pu to 0.16 s,
//                  0.45 pu to 0.32 s, 0.65 pu to 3.0 s, then linear to 0.88 pu at 5.0 s.
// After its last point each curve stays at its final voltage.
#pragma once

#include <string>
#include <vector>

namespace ibrsim {

struct LvrtCurve {
  std::string name, source;
  // Breakpoints (t_s, u_pu); between two points the curve is linear, and a repeated time is a
  // step.
  std::vector<std::pair<double, double>> points;

  double voltage_at(double t_since_fault_s) const;
  double last_time_s() const { return points.back().first; }
};

// The named curve; throws InputError listing the known names.
const LvrtCurve& lvrt_curve(const std::string& name);
std::vector<std::string> lvrt_curve_names();

}  // namespace ibrsim
