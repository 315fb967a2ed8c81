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

}  // namespace ibrsim
