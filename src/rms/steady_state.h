// The pre-fault steady state of a scenario's devices: every converter aligned (θ_v = 0) with
// the LVRT law applied to its voltage, every motor at the slip that draws its p_mw, the
// network equations satisfied. Solved by damped Newton on the static equations.
#pragma once

#include <vector>

#include "control/lvrt.h"
#include "rms/ports.h"

namespace ibrsim {

struct SteadyState {
  std::vector<Complex> v_port;          // port voltages (system pu)
  std::vector<double> converter_delta;  // δ_c0
  std::vector<DqCurrent> converter_i;   // PLL-frame currents (converter base)
  std::vector<bool> converter_lvrt;     // LVRT active in the steady state (U_c0 < U_low)
  std::vector<double> motor_slip;       // s0
  std::vector<double> motor_t0;         // T_0 of the torque law
};

// Throws NumericalError when there is no steady state (with the failing quantity).
SteadyState solve_steady_state(const Scenario& s, PortNetwork& ports);

// The static current of a converter at |V| = u with θ_v = 0 (the law below U_low, the
// references above; the d reference of a DC link at its nominal voltage).
DqCurrent steady_current(const GflConverterParams& c, double u_pu);

}  // namespace ibrsim
