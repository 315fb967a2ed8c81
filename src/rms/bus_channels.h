// The bus voltage channels of the RMS engine (`bus.NAME.u_pu`, `bus.NAME.angle_deg`,
// sim/outputs.h). In the buses' formulation every bus voltage is a variable of the DAE and is
// read as it is. In the ports' formulation, the network reduced to the devices' buses and the
// buses asked for, whose voltages follow from the devices' injected currents in the topology in
// force, V_B = u_open_B + Z_B,ports · I_ports (the same reduction the engine's port equations
// use).
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

#include "rms/rms_model.h"
#include "sim/outputs.h"
#include "sim/ports.h"

namespace ibrsim {

class RmsBusChannels {
 public:
  RmsBusChannels(const Scenario& s, const DeviceSet& d, const OutputLayout& layout,
                 const NetworkRows& rows);
  // Writes the bus channels of `row` (columns as the layout names them) at the state y.
  void fill(const RmsModel& model, double t, const double* y, std::vector<double>& row);

 private:
  const OutputLayout* layout_;
  std::size_t devices_;
  std::vector<std::size_t> fault_buses_;  // the unbalanced faults' buses (ports after the rest)
  std::vector<std::size_t> node_;         // buses' formulation: each recorded bus's node
  std::unique_ptr<PortNetwork> net_;      // ports' formulation
};

}  // namespace ibrsim
