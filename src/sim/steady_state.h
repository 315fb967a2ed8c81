// The pre-fault steady state of a scenario's devices: each device's static unknowns (a
// converter's PLL angle with θ_v = 0 and the LVRT law applied to its voltage, a motor's slip at
// which it draws its p_mw) and the port voltages, with the network equations satisfied. Solved by
// damped Newton on the devices' static equations (Device::steady_equations), started from each
// device's own guess against the network seen from its bus.
#pragma once

#include <vector>

#include <Eigen/Dense>

#include "sim/bus_network.h"
#include "sim/device_set.h"
#include "sim/ports.h"

namespace ibrsim {

struct SteadyState {
  // The node voltages (system pu): the ports' (the PortNetwork form) or every bus's (BusNetwork).
  std::vector<Complex> v_node;
  std::vector<std::vector<double>> x;  // per device (DeviceSet::all order), its static unknowns
};

// Solves, then fixes every device's operating point (Device::set_operating_point). Throws
// NumericalError when there is no steady state (with the failing quantity).
SteadyState solve_steady_state(DeviceSet& devices, PortNetwork& ports);
// The same on every bus (sim/bus_network.h), with a sparse Newton matrix: the network's rows are
// Y, the devices' rows and their injections are differenced device by device, so an iteration
// costs in proportion to the network's size. Started from the power flow's voltages where the
// run has them (each device's guess against its bus held there), else from the open-circuit
// voltages and each device's Thevenin equivalent.
SteadyState solve_steady_state(DeviceSet& devices, BusNetwork& net);

// The resistance (pu) an ideal source (z = 0) stands behind in a three-phase circuit: the EMT
// engine's and the ngspice netlist's (studies/spice_export.h).
inline constexpr double kIdealSourceR_pu = 1e-6;

// The phasor voltage of every bus at the operating point (after solve_steady_state): the
// sources, and every device's injection at its operating point, an ideal source behind
// kIdealSourceR_pu. Where a three-phase model of the network starts from.
Eigen::VectorXcd network_phasors(const Scenario& s, const DeviceSet& d);

}  // namespace ibrsim
