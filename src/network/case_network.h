// The dynamic network of a MATPOWER case (network/powerflow.h): its buses, named by the case's
// bus numbers ("8"), its branches in service as pi sections named "F-T" ("F-T-K" for the K-th of
// parallel circuits, counted as [network.branch.F-T-K] counts them), and its fixed shunts
// (G_s, B_s) as impedances. The loads are not in it: they become impedances at the solved
// voltage when a dynamic run is initialised from the power flow (sim/power_flow_init.h).
#pragma once

#include <string>
#include <vector>

#include "network/network.h"
#include "network/powerflow.h"

namespace ibrsim {

Network network_of_case(const PowerSystemCase& c);

// The names network_of_case gives the case's branches, in the case's order.
std::vector<std::string> case_branch_names(const PowerSystemCase& c);

}  // namespace ibrsim
