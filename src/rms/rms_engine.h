// The RMS (phasor) engine: integrates the RmsModel DAE with SUNDIALS IDA (variable-order,
// variable-step BDF), locating every discontinuity — fault application and clearing (time
// events), LVRT entry/exit, decoupled activation and release, limiter kinks (root functions) —
// and restarting from consistent values after each.
#pragma once

#include <string>

#include "core/simulation_result.h"
#include "io/scenario.h"

namespace ibrsim {

struct RmsOptions {
  std::string converter;  // whose quantities go into the series (default: the first)
};

// Throws InputError for an unusable scenario, NumericalError (with time and state) when the
// solver cannot proceed. Loss of synchronism is reported in summary["synchronism"].
SimulationResult simulate_rms(const Scenario& s, const RmsOptions& options = {});

}  // namespace ibrsim
