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
#include <optional>
#include <string>
#include <utility>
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
  // With negative-sequence sources (RmsModel::negative_sequence): the fault's solution and the
  // negative-sequence voltages from the model's own rows.
  void fill_with_sources(const RmsModel& model, double t, const double* y,
                         const std::vector<Complex>& inj, std::vector<Complex> current,
                         std::vector<double>& row);
  // The network seen from fault f's bus without it, the ports' currents in: its Thevenin
  // voltage and impedance.
  std::pair<Complex, Complex> fault_thevenin(std::size_t f, const std::vector<bool>& active,
                                             const std::vector<bool>& tripped,
                                             const std::vector<Complex>& current) const;
  // Device i's sequence voltages and currents (I1 its injection; I2 a source's own, else from
  // its negative-sequence admittance; I0 from its zero-sequence one) into its columns.
  void put_device(std::size_t i, const Device& dev, Complex v1, Complex v2, Complex v0, Complex i1,
                  std::optional<Complex> i2_source, std::vector<double>& row) const;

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
  std::vector<bool> no_zero_path_;
  std::vector<double> base_;  // per device: its current base over the system's (converters)  // per
                              // fault: applied on an island without one
};

}  // namespace ibrsim
