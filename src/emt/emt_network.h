// The network's part of the EMT engine's three-phase circuit (docs/MODEL.md §7, §16): branches
// (with breakers where protection can trip them, a line's phases coupled through its
// zero-sequence data), shunts, sources (behind a coupled impedance when they have a z0 of their
// own) and faults (a switch per leg, each opening at its own current zero). The devices attach
// themselves to the same circuit (Device::emt_attach).
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "core/complex.h"
#include "io/scenario.h"
#include "network/emt_circuit.h"
#include "network/three_phase.h"

namespace ibrsim {

// The network's part of the three-phase circuit: branches (with breakers where protection can
// trip them), shunts, sources, faults. Devices attach themselves to it (Device::emt_attach).
struct EmtNetwork {
  int nodes = 0;
  std::vector<double> v_init;                  // initial node voltages
  std::vector<std::vector<int>> fault_switch;  // per fault: one switch per leg (fault_legs)
  // Per fault and phase, the switch whose current (a -> b) is that phase's current into the
  // fault, and its sign (−1 for a line-to-line fault's second phase); −1: the phase is not
  // faulted.
  std::vector<std::array<int, 3>> phase_switch;
  std::vector<std::array<double, 3>> phase_sign;
  std::vector<std::vector<int>> breaker_switch;  // per branch: 6 switches (both ends) or none
  struct GridSource {
    Complex u;
    int el[3];
    int coupled;          // the coupled R-L group of a source with its own z0, or −1
    RotatingFrame frame;  // e^{jω0·t}
  };
  std::vector<GridSource> grid_sources;
  std::vector<std::string> notes;  // for the summary (default sequence data)
};

inline int bus_node(std::size_t bus, int phase) {
  return static_cast<int>(3 * bus) + phase;
}

// The circuit's nodes for the network: three per bus, then the faults' own (a reactive leg's,
// a fault point), then the breakers' line-side nodes.
int network_nodes(const Scenario& s);
// Builds the network's elements into `circuit` (sized by network_nodes) and sets their initial
// currents from the phasor solution v0 (by bus). Throws InputError for what the EMT engine
// cannot represent (a negative resistance, a negative-sequence impedance other than z, a
// zero-sequence charging above b, zero-sequence data on a transformer).
EmtNetwork build_network(const Scenario& s, const Eigen::VectorXcd& v0, double w0,
                         EmtCircuit& circuit);

}  // namespace ibrsim
