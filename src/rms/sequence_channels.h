// The RMS engine's channels of an unbalanced fault (docs/MODEL.md §16): every fault's phase
// currents FAULT.i_a_pu, i_b_pu, i_c_pu (phasor magnitudes, system base) and every device's
// sequence voltages DEVICE.u1_pu, u2_pu, u0_pu, from the positive-sequence solution the engine
// integrates and the applied unbalanced fault's sequence equivalent (network/sequence_network.h).
// The network is reduced to the devices' buses and the faults' (a port equivalent of its own, in
// either formulation); a fault's current is its bus's Thevenin voltage without that fault over
// the Thevenin impedance plus its shunt (z, or the unbalanced fault's Z_f1), with the devices'
// injections of the state: exact, and defined for a bolted fault too.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "rms/rms_model.h"
#include "sim/outputs.h"
#include "sim/ports.h"

namespace ibrsim {

class RmsSequenceChannels {
 public:
  RmsSequenceChannels(const Scenario& s, const DeviceSet& d, const OutputLayout& layout);
  // Writes the fault and sequence columns of `row` at the state y.
  void fill(const RmsModel& model, double t, const double* y, std::vector<double>& row);
  // For the summary: the lines on default zero-sequence data, and each unbalanced fault that
  // found no zero-sequence path.
  std::vector<std::string> notes() const;

 private:
  // The applied open conductor's break solution from the ports' voltages (the devices'
  // injections `current` by port).
  BreakSequenceSolution open_conductor(const std::vector<Complex>& current,
                                       const std::vector<bool>& active,
                                       const std::vector<bool>& tripped,
                                       const BreakSequenceEquivalent& oc) const;
  const Scenario* s_;
  const OutputLayout* layout_;
  std::size_t devices_;
  std::unique_ptr<PortNetwork> net_;
  std::vector<bool> no_zero_path_;  // per fault: applied on an island without one
};

}  // namespace ibrsim
