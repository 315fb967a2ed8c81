#include "sim/device_set.h"

#include <stdexcept>

namespace ibrsim {

std::vector<std::size_t> DeviceSet::buses() const {
  std::vector<std::size_t> b;
  for (const auto& d : all) b.push_back(d->bus());
  return b;
}

std::size_t DeviceSet::index_of(const std::string& name) const {
  for (std::size_t i = 0; i < all.size(); ++i)
    if (all[i]->name() == name) return i;
  throw std::out_of_range("no device " + name);
}

void add_machines_as_sources(const DeviceSet& d, Network& net) {
  for (const SyncMachine* m : d.machines) {
    const Thevenin e = m->transient_source();
    net.sources.push_back({"machine " + m->name(), m->bus(), e.u_pu, e.z_pu});
  }
}

DeviceSet make_devices(const Scenario& s) {
  DeviceSet set;
  for (const auto& p : s.converters) {
    auto d = std::make_unique<GflConverter>(p, s.base);
    set.converters.push_back(d.get());
    set.all.push_back(std::move(d));
  }
  for (const auto& p : s.motors) {
    auto d = std::make_unique<InductionMotor>(p, s.base);
    set.motors.push_back(d.get());
    set.all.push_back(std::move(d));
  }
  for (const auto& p : s.machines) {
    auto d = std::make_unique<SyncMachine>(p, s.base);
    set.machines.push_back(d.get());
    set.all.push_back(std::move(d));
  }
  return set;
}

}  // namespace ibrsim
