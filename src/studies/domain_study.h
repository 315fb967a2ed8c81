// `ibrsim domain` on any scenario the plane can represent: the post-fault stability domain of
// analysis/domain.h, after the reduction it cannot make itself. A scenario built on a MATPOWER
// case is initialised from its power flow (sim/power_flow_init.h: loads as impedances at the
// solved voltages), and each synchronous machine becomes a fixed source E′ behind r_a + j·x′_d at
// its operating point, as `ibrsim analyze` sees it (the first-swing view; docs/MODEL.md §8): the
// domain is the converter's PLL plane against that network, the machines' own swings aside.
// Motors are still refused (the plane is for impedance loads, Section IV-B).
#pragma once

#include "analysis/domain.h"
#include "io/scenario.h"

namespace ibrsim {

DomainResult domain_study(const Scenario& s, const DomainOptions& o);

}  // namespace ibrsim
