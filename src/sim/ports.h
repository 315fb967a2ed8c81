// The network as the dynamic engines and the steady state see it: reduced to the buses where
// devices inject current (the ports), one Kron-reduced equivalent per topology (applied faults,
// tripped branches), cached.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "core/error.h"
#include "io/scenario.h"
#include "network/thevenin.h"

namespace ibrsim {

// A topology of the run: the applied faults as shunts, the branches opened by the tripped
// faults' protection, and the applied faults' names (for messages).
struct FaultedTopology {
  std::vector<Shunt> extra;
  std::vector<std::size_t> open;
  std::string names;
};
FaultedTopology faulted_topology(const Scenario& s, const std::vector<bool>& active,
                                 const std::vector<bool>& tripped);
// Builds a topology's network form with `build(network, extra shunts)`; an InputError from it is
// rethrown naming the scenario file and the faults.
template <class Build>
auto build_topology(const Scenario& s, const FaultedTopology& t, const Build& build) {
  try {
    return t.open.empty() ? build(s.network, t.extra)
                          : build(without_branches(s.network, t.open), t.extra);
  } catch (const InputError& e) {
    throw InputError({s.file, 0, {}}, "",
                     fmt::format("network with fault(s) [{}] applied{}: {}", t.names,
                                 t.open.empty() ? "" : " and tripped branches open", e.message()));
  }
}

class PortNetwork {
 public:
  // One port per distinct bus of `device_buses`.
  PortNetwork(const Scenario& s, const std::vector<std::size_t>& device_buses);

  std::size_t size() const { return buses_.size(); }
  std::size_t port_of_device(std::size_t device) const { return device_port_[device]; }
  std::size_t bus_of_port(std::size_t port) const { return buses_[port]; }
  const Scenario& scenario() const { return *scenario_; }

  // V_ports = u_open + Z·I_ports with the faults flagged in `active` applied and the branches
  // of the faults flagged in `tripped` open (empty: none). Throws InputError when that topology
  // is singular.
  const PortEquivalent& equivalent(const std::vector<bool>& active,
                                   const std::vector<bool>& tripped = {});
  const PortEquivalent& pre_fault() { return equivalent(std::vector<bool>(fault_count_, false)); }

 private:
  const Scenario* scenario_;
  std::size_t fault_count_;
  std::vector<std::size_t> buses_;
  std::vector<std::size_t> device_port_;
  std::map<std::pair<std::vector<bool>, std::vector<bool>>, PortEquivalent> cache_;
};

}  // namespace ibrsim
