// The network as the dynamic engines see it: reduced to the buses where devices inject current
// (converters, motors), one Kron-reduced equivalent per set of applied faults, cached.
#pragma once

#include <map>
#include <vector>

#include "io/scenario.h"
#include "network/thevenin.h"

namespace ibrsim {

class PortNetwork {
 public:
  explicit PortNetwork(const Scenario& s);

  std::size_t size() const { return buses_.size(); }
  std::size_t converter_port(std::size_t converter) const { return converter_port_[converter]; }
  std::size_t motor_port(std::size_t motor) const { return motor_port_[motor]; }
  std::size_t bus_of_port(std::size_t port) const { return buses_[port]; }

  // V_ports = u_open + Z·I_ports with the faults flagged in `active` applied and the branches
  // of the faults flagged in `tripped` open (empty: none). Throws InputError when that topology
  // is singular.
  const PortEquivalent& equivalent(const std::vector<bool>& active,
                                   const std::vector<bool>& tripped = {});

 private:
  const Scenario* scenario_;
  std::vector<std::size_t> buses_;
  std::vector<std::size_t> converter_port_, motor_port_;
  std::map<std::pair<std::vector<bool>, std::vector<bool>>, PortEquivalent> cache_;
};

}  // namespace ibrsim
