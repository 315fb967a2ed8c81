// The grid-following converter (SPEC.md §3): one description, used by the analysis and by every
// engine. Currents and K_q are on the converter's rating s_mva; voltages in pu.
#pragma once

#include <cstddef>
#include <string>

#include "control/lvrt.h"
#include "control/pll.h"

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

struct GflConverterParams {
  std::string name;
  std::size_t bus = 0;
  double s_mva = 100.0;  // S_c
  CurrentRefs refs;
  PllParams pll;
  LvrtParams lvrt;
  ConverterDynamics dynamics;
};

}  // namespace ibrsim
