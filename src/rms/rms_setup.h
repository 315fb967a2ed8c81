// How the RMS engine assembles a run (rms_engine.cc), for the studies that work on its model
// too (studies/smallsignal.h): the network in the formulation the scenario asks for
// (SimulationParams::rms_network, rms/network_rows.h) with its devices' steady state, and the
// linear-solver piece that goes with that formulation.
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

#include "io/scenario.h"
#include "rms/jacobian_piece.h"
#include "rms/negative_sequence_rows.h"
#include "rms/network_rows.h"
#include "rms/rms_model.h"
#include "sim/bus_network.h"
#include "sim/device_set.h"
#include "sim/ports.h"
#include "sim/steady_state.h"

namespace ibrsim {

struct RmsNetwork {
  std::unique_ptr<PortNetwork> ports;  // the ports' formulation
  std::unique_ptr<BusNetwork> buses;   // the buses'
  std::unique_ptr<NetworkRows> rows;
  // The negative-sequence rows when devices inject negative-sequence current (the unbalanced
  // faults' buses are then ports too); null otherwise.
  std::unique_ptr<NegativeSequenceRows> negative;
  SteadyState ss;
};

// Solves the steady state (fixing every device's operating point). Throws as
// solve_steady_state does.
RmsNetwork set_up_rms_network(const Scenario& s, DeviceSet& devices);

// The piece for the model's formulation: GroupedDenseJacobian on the ports, SparseBusJacobian on
// the buses (which also gives the model its sparse Newton step for make_consistent).
std::unique_ptr<JacobianPiece> make_jacobian_piece(RmsModel& model, const RmsNetwork& net,
                                                   double rtol, double atol);

// A fault applied or cleared at t: the time events of a run, in order (stable: at one instant,
// in the faults' order).
struct TimeEvent {
  double t;
  std::size_t fault;
  bool apply;  // true: fault applied, false: cleared
};
std::vector<TimeEvent> time_events(const Scenario& s);

// Time events closer than this are applied together (fault instants are given to the µs).
inline constexpr double kEventMergeS = 1e-9;

}  // namespace ibrsim
