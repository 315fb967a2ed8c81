#include "rms/ports.h"

#include <algorithm>

#include <fmt/format.h>

#include "core/error.h"

namespace ibrsim {

PortNetwork::PortNetwork(const Scenario& s) : scenario_(&s) {
  auto port_of = [&](std::size_t bus) {
    auto it = std::find(buses_.begin(), buses_.end(), bus);
    if (it != buses_.end()) return static_cast<std::size_t>(it - buses_.begin());
    buses_.push_back(bus);
    return buses_.size() - 1;
  };
  for (const auto& c : s.converters) converter_port_.push_back(port_of(c.bus));
  for (const auto& m : s.motors) motor_port_.push_back(port_of(m.bus));
}

const PortEquivalent& PortNetwork::equivalent(const std::vector<bool>& active,
                                              const std::vector<bool>& tripped) {
  std::vector<bool> trip = tripped;
  trip.resize(scenario_->faults.size(), false);
  const auto key = std::pair{active, trip};
  auto it = cache_.find(key);
  if (it != cache_.end()) return it->second;
  std::vector<Shunt> extra;
  std::vector<std::size_t> open;
  std::string names;
  for (std::size_t f = 0; f < active.size(); ++f) {
    const FaultParams& fp = scenario_->faults[f];
    if (active[f]) {
      extra.push_back(fp.as_shunt());
      names += (names.empty() ? "" : ", ") + fp.name;
    }
    if (trip[f]) open.insert(open.end(), fp.trip_branches.begin(), fp.trip_branches.end());
  }
  try {
    return cache_
        .emplace(key, reduce_to_ports(without_branches(scenario_->network, open), buses_, extra))
        .first->second;
  } catch (const InputError& e) {
    throw InputError({scenario_->file, 0, {}}, "",
                     fmt::format("network with fault(s) [{}] applied{}: {}", names,
                                 open.empty() ? "" : " and tripped branches open", e.message()));
  }
}

}  // namespace ibrsim
