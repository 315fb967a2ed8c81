// `ibrsim powerflow`: the AC power flow (network/powerflow.h) of a MATPOWER case file.
#pragma once

#include <string>
#include <vector>

#include "network/powerflow.h"

namespace ibrsim {

struct PowerFlowStudy {
  PowerSystemCase system;
  PowerFlowResult result;
};

// Reads `path` (a MATPOWER case, ".m") and solves its power flow. Throws InputError for a file
// it refuses or options out of range; a flow that does not converge is returned as such.
PowerFlowStudy power_flow_study(const std::string& path, const PowerFlowOptions& options);

// The NumericalError of a flow that did not converge: the reason, the largest mismatch and the
// case's number of its bus.
[[noreturn]] void throw_not_converged(const PowerFlowStudy& study);

}  // namespace ibrsim
