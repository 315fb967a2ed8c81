// The EMT engine: three-phase instantaneous simulation on the EmtCircuit nodal solver, fixed
// step (simulation.step_s, default 20 µs), with the grid-following converter as an averaged
// controlled current source driven by the same control code as the RMS engine (SRF-PLL on the
// measured PCC voltage, LVRT laws and switching logic, measurement lags, exact transport delay,
// current lag, DC link), and induction motors as fifth-order flux models. Fundamental quantities
// in the output are the PLL-frame dq values.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "core/simulation_result.h"
#include "io/scenario.h"

namespace ibrsim {

struct EmtOptions {
  std::string converter;   // whose quantities go into the series (default: the first)
  bool waveforms = false;  // also fill SimulationResult::waveforms (PCC v_abc, i_abc)
  // As RmsOptions::stop_when: called with every output row; true ends the run there and
  // summary["stopped_early_s"] holds the time.
  std::function<bool(const std::vector<double>& row)> stop_when;
};

// Throws InputError for an unusable scenario, NumericalError when the steady state does not
// exist. Induction motors are the fifth-order model (docs/MODEL.md §7).
SimulationResult simulate_emt(const Scenario& s, const EmtOptions& options = {});

}  // namespace ibrsim
