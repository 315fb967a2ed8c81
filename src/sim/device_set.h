// The devices of a scenario, built from its parameter tables: the registry. Adding a device
// type is one folder in src/devices/ (its parameters, both faces, its guards and channels), its
// reader in io/scenario.cc, and one line here (docs/ARCHITECTURE.md, "Adding a device").
#pragma once

#include <memory>
#include <vector>

#include "devices/device.h"
#include "devices/gfl_converter/gfl_converter.h"
#include "devices/induction_motor/induction_motor.h"
#include "devices/sync_machine/sync_machine.h"
#include "io/scenario.h"
#include "network/network.h"

namespace ibrsim {

struct DeviceSet {
  // Converters first, in file order, then motors, then machines.
  std::vector<std::unique_ptr<Device>> all;
  std::vector<GflConverter*> converters;  // Scenario::converters order
  std::vector<InductionMotor*> motors;    // Scenario::motors order
  std::vector<SyncMachine*> machines;     // Scenario::machines order

  std::vector<std::size_t> buses() const;
  // Index in `all` of the device named `name`; throws std::out_of_range when absent.
  std::size_t index_of(const std::string& name) const;
};

// A fresh set for one run (devices hold the state of a run).
DeviceSet make_devices(const Scenario& s);

// Each synchronous machine of `d`, at the operating point its steady state set, added to `net`
// as the source E′ behind r_a + j·x′_d it is in the first swing (SyncMachine::transient_source):
// how the static analyses (`analyze`, `domain`) see machines.
void add_machines_as_sources(const DeviceSet& d, Network& net);

}  // namespace ibrsim
