// `ibrsim powerflow`: the AC power flow (network/powerflow.h) of a MATPOWER case file, or of a
// scenario built on one (`[network] matpower`, its edits and `[powerflow]` options).
#pragma once

#include <string>
#include <vector>

#include "io/scenario.h"
#include "network/powerflow.h"

namespace ibrsim {

struct PowerFlowStudy {
  PowerSystemCase system;
  PowerFlowOptions options;
  PowerFlowResult result;
};

// Options given on the command line or in Python, each over the scenario's when set.
struct PowerFlowOverrides {
  std::optional<bool> flat_start, q_limits;
  std::optional<double> tol;
  std::optional<int> max_iter;
  OptionNaming naming = OptionNaming::kCli;
};

// `path` is a MATPOWER case (".m": its data, the options' defaults) or a scenario with
// `[network] matpower` (its `overrides` applied, its `[powerflow]` options). Throws InputError
// for input it refuses; a flow that does not converge is returned as such.
PowerFlowStudy power_flow_study(const std::string& path, const std::vector<std::string>& overrides,
                                const PowerFlowOverrides& options);
// The power flow of a scenario built on a MATPOWER case, with its own options.
PowerFlowStudy power_flow_study(const Scenario& s);

// The NumericalError of a flow that did not converge: the reason, the largest mismatch and the
// case's number of its bus.
[[noreturn]] void throw_not_converged(const PowerFlowStudy& study);

}  // namespace ibrsim
