#include "sim/ports.h"

#include <algorithm>

#include <fmt/format.h>

#include "core/error.h"

namespace ibrsim {

PortNetwork::PortNetwork(const Scenario& s, const std::vector<std::size_t>& device_buses)
    : scenario_(&s), fault_count_(s.faults.size()) {
  for (std::size_t bus : device_buses) {
    auto it = std::find(buses_.begin(), buses_.end(), bus);
    if (it != buses_.end()) {
      device_port_.push_back(static_cast<std::size_t>(it - buses_.begin()));
    } else {
      buses_.push_back(bus);
      device_port_.push_back(buses_.size() - 1);
    }
  }
}

FaultedTopology faulted_topology(const Scenario& s, const std::vector<bool>& active,
                                 const std::vector<bool>& tripped) {
  FaultedTopology t;
  for (std::size_t f = 0; f < active.size(); ++f) {
    const FaultParams& fp = s.faults[f];
    if (active[f]) {
      t.extra.push_back(fp.as_shunt());
      t.names += (t.names.empty() ? "" : ", ") + fp.name;
    }
    if (f < tripped.size() && tripped[f])
      t.open.insert(t.open.end(), fp.trip_branches.begin(), fp.trip_branches.end());
  }
  return t;
}

const PortEquivalent& PortNetwork::equivalent(const std::vector<bool>& active,
                                              const std::vector<bool>& tripped) {
  std::vector<bool> trip = tripped;
  trip.resize(scenario_->faults.size(), false);
  const auto key = std::pair{active, trip};
  auto it = cache_.find(key);
  if (it != cache_.end()) return it->second;
  const FaultedTopology t = faulted_topology(*scenario_, active, trip);
  return cache_
      .emplace(key, build_topology(*scenario_, t,
                                   [&](const Network& net, const std::vector<Shunt>& extra) {
                                     return reduce_to_ports(net, buses_, extra);
                                   }))
      .first->second;
}

}  // namespace ibrsim
