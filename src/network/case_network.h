// The dynamic network of a MATPOWER case (network/powerflow.h): its buses, named by the case's
// bus numbers ("8"), its branches in service as pi sections named "F-T" ("F-T-K" for the K-th of
// parallel circuits, counted as [network.branch.F-T-K] counts them), and its fixed shunts
// (G_s, B_s) as impedances. The loads are not in it: they become impedances at the solved
// voltage when a dynamic run is initialised from the power flow (sim/power_flow_init.h).
#pragma once

#include <string>

#include "network/network.h"
#include "network/powerflow.h"

namespace ibrsim {

Network network_of_case(const PowerSystemCase& c);

// The name network_of_case gives branch `k` of the case.
std::string case_branch_name(const PowerSystemCase& c, std::size_t k);

}  // namespace ibrsim
