// The EMT engine: three-phase instantaneous simulation on the EmtCircuit nodal solver, fixed
// step (simulation.step_s, default 20 µs). The engine maps the network (branches, breakers,
// shunts, sources, faults) to the circuit; the devices attach their own EMT faces
// (Device::emt_attach) and are stepped through the device interface: before each step they set
// their sources or injections, after it they sample the solution, their guards are sign-checked,
// and they advance their states. A non-finite or diverged state ends the run with a
// NumericalError. Fundamental quantities in the output are the devices' meters (one-cycle
// averages of PLL-frame dq quantities).
#pragma once

#include <array>
#include <functional>
#include <string>
#include <vector>

#include "core/simulation_result.h"
#include "io/scenario.h"

namespace ibrsim {

// The most steps an EMT run may take (t_end_s / step_s).
inline constexpr double kMaxEmtSteps = 1e10;

struct EmtOptions {
  std::string converter;   // whose quantities go into the series (default: the first)
  bool waveforms = false;  // also fill SimulationResult::waveforms (PCC v_abc, i_abc)
  // As RmsOptions::stop_when: called with every output row; true ends the run there and
  // summary["stopped_early_s"] holds the time.
  std::function<bool(const std::vector<double>& row)> stop_when;
  // Called after every step (also the shortened and the damping ones) with its time and, per
  // fault in the scenario's order, the instantaneous current from the network into the fault in
  // phases a, b, c (pu of the peak phase base: a 1 pu rms phasor is a sinusoid of amplitude 1;
  // 0 in a phase the fault does not touch or while it is open). An open conductor's: the current
  // through each pole of its branch, from its from bus into the branch.
  std::function<void(double t, const std::vector<std::array<double, 3>>& fault_currents)> on_step;
};

// Throws InputError for an unusable scenario or a setting the EMT faces cannot represent (a step
// too coarse for a device), NumericalError when the steady state does not exist or the solution
// diverges. Induction motors are the fifth-order model (docs/MODEL.md §7).
SimulationResult simulate_emt(const Scenario& s, const EmtOptions& options = {});

}  // namespace ibrsim
