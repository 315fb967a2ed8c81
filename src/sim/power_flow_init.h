// A dynamic run on a MATPOWER case starts from its power flow (issue #11, docs/MODEL.md §15):
//  - each converter is a PQ injection at its bus of what its steady state delivers there
//    (I_cd,ref and I_cq,ref at the solved voltage): the flow and the converters' steady state
//    are iterated until they agree (1e-9 pu);
//  - each load becomes, at its solved voltage V, an impedance drawing the same P + jQ; with
//    [network.motor_load] a share of its P is an induction motor (rated P_motor / loading),
//    and the impedance draws the rest of P + jQ at V, so the bus still draws the case's load;
//  - each machine is dispatched with its generators' solved P and |V| (the island's slack bus:
//    |V| and the angle), and started from the solved voltage and S; the steady state of the
//    devices then reproduces the power flow, and the machines' angles, fluxes, field voltages
//    and controller states follow from it (SyncMachine::set_operating_point).
// The loads are constant impedance in both engines (constant power would have no EMT
// counterpart and no solution in deep faults).
#pragma once

#include <optional>
#include <string_view>

#include "io/scenario.h"

namespace ibrsim {

// The power flow of a scenario built on a MATPOWER case with its converters as injections: the
// case with each converter's P + jQ at its solved voltage taken off its bus's load (a note says
// so), and the flow's result. Not converged: returned as such.
struct ConverterPowerFlow {
  PowerSystemCase flow_case;
  PowerFlowResult result;
};
ConverterPowerFlow power_flow_with_converters(const Scenario& s);

// The scenario ready for a dynamic run: `s` itself when it is not built on a case or is
// initialised already, else the initialised copy, kept in `storage`. `what` names the study
// for refusals (Scenario::require_dynamic). Throws NumericalError (no power-flow solution, no
// steady state) and InputError.
const Scenario& dynamic_scenario(const Scenario& s, std::optional<Scenario>& storage,
                                 std::string_view what);

// The work: the copy with its loads, motors and machine dispatch from the power flow.
Scenario initialize_from_power_flow(const Scenario& s, std::string_view what);

}  // namespace ibrsim
