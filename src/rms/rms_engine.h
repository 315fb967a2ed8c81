// The RMS (phasor) engine: integrates the RmsModel DAE with SUNDIALS IDA (variable-order,
// variable-step BDF), locating every discontinuity — fault application and clearing (time
// events), LVRT entry/exit, decoupled activation and release, limiter kinks (root functions) —
// and restarting from consistent values after each.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "core/simulation_result.h"
#include "io/scenario.h"

namespace ibrsim {

struct RmsOptions {
  std::string converter;  // whose quantities go into the series (default: the first)
  // Called with every output row (columns of SimulationResult::series); returning true ends the
  // run there (e.g. a CCT probe whose outcome is already known). summary["stopped_early_s"] then
  // holds the time.
  std::function<bool(const std::vector<double>& row)> stop_when;
};

// Throws InputError for an unusable scenario, NumericalError (with time and state) when the
// solver cannot proceed. Loss of synchronism is reported in summary["synchronism"].
SimulationResult simulate_rms(const Scenario& s, const RmsOptions& options = {});

}  // namespace ibrsim
