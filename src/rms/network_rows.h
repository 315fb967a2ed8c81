// The network's rows of the RMS DAE, in one of two formulations (docs/ARCHITECTURE.md, "Two
// network formulations"). Either way the network's unknowns are the voltages of its nodes, the
// first 2·nodes() variables of y (real and imaginary part of each), and the devices inject
// their currents at the node of their bus:
//  - ports (PortRows): the network Kron-reduced to the buses with devices, a dense equivalent
//    V_ports = u_open + Z·I_ports per topology; its rows are V − u_open − Z·I. The right shape
//    for the paper's 2–9 buses: a handful of unknowns;
//  - buses (BusRows): every bus a node, its rows the current balance Y·V − I_src − I (sim/
//    bus_network.h). Sparse: thousands of buses cost in proportion to their number.
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "core/complex.h"
#include "core/error.h"
#include "io/scenario.h"
#include "sim/bus_network.h"
#include "sim/ports.h"

namespace ibrsim {

// Above this many buses, simulation.rms_network = "auto" takes the buses' formulation
// (docs/ARCHITECTURE.md, "Two network formulations": measured, where the two cost the same).
// A network without devices has no ports: "auto" takes the buses there too (its bus voltages are
// then the DAE, all algebraic), and "ports" is refused.
inline constexpr std::size_t kAutoBusesThreshold = 20;

inline bool uses_bus_formulation(const Scenario& s) {
  const std::string& f = s.simulation.rms_network;
  const bool devices = !s.converters.empty() || !s.motors.empty() || !s.machines.empty();
  if (f == "ports" && !devices)
    throw InputError({s.file, 0, {}}, "simulation.rms_network",
                     "\"ports\" needs a device (converter, motor or machine): a network without "
                     "devices has no ports (use \"buses\" or \"auto\")");
  return f == "buses" ||
         (f == "auto" && (s.network.buses.size() > kAutoBusesThreshold || !devices));
}

class NetworkRows {
 public:
  virtual ~NetworkRows() = default;
  virtual std::size_t nodes() const = 0;
  virtual std::size_t node_of_device(std::size_t device) const = 0;
  // The node that is this bus, if the formulation keeps it.
  virtual std::optional<std::size_t> node_of_bus(std::size_t bus) const = 0;
  virtual std::size_t bus_of_node(std::size_t node) const = 0;
  // The faults applied (and the ones whose trip_branches have opened): the topology in force.
  virtual void set_topology(const std::vector<bool>& active, const std::vector<bool>& tripped) = 0;
  // Rows 0 … 2·nodes() − 1 of F from the node voltages (the start of y) and the current the
  // devices inject at each node.
  virtual void residual(const double* y, const Complex* injected, double* r) const = 0;
  // The structural pattern, for every topology: the network rows a node-voltage column
  // (0 … 2·nodes() − 1) enters directly, and the rows the current injected at a node enters.
  virtual std::vector<int> voltage_rows(int column) const = 0;
  virtual std::vector<int> injection_rows(std::size_t node) const = 0;
};

class PortRows final : public NetworkRows {
 public:
  explicit PortRows(PortNetwork& ports) : ports_(&ports) {}
  std::size_t nodes() const override { return ports_->size(); }
  std::size_t node_of_device(std::size_t i) const override { return ports_->port_of_device(i); }
  std::optional<std::size_t> node_of_bus(std::size_t bus) const override;
  std::size_t bus_of_node(std::size_t node) const override { return ports_->bus_of_port(node); }
  void set_topology(const std::vector<bool>& active, const std::vector<bool>& tripped) override {
    eq_ = &ports_->equivalent(active, tripped);
  }
  void residual(const double* y, const Complex* injected, double* r) const override;
  std::vector<int> voltage_rows(int column) const override { return {column}; }
  std::vector<int> injection_rows(std::size_t node) const override;

 private:
  PortNetwork* ports_;
  const PortEquivalent* eq_ = nullptr;
};

class BusRows final : public NetworkRows {
 public:
  BusRows(BusNetwork& net, const std::vector<std::size_t>& device_buses)
      : net_(&net), device_bus_(device_buses) {}
  std::size_t nodes() const override { return net_->size(); }
  std::size_t node_of_device(std::size_t i) const override { return device_bus_[i]; }
  std::optional<std::size_t> node_of_bus(std::size_t bus) const override { return bus; }
  std::size_t bus_of_node(std::size_t node) const override { return node; }
  void set_topology(const std::vector<bool>& active, const std::vector<bool>& tripped) override {
    top_ = &net_->topology(active, tripped);
  }
  void residual(const double* y, const Complex* injected, double* r) const override;
  std::vector<int> voltage_rows(int column) const override;
  std::vector<int> injection_rows(std::size_t node) const override {
    return {static_cast<int>(2 * node), static_cast<int>(2 * node + 1)};
  }
  const BusNetwork& network() const { return *net_; }
  const BusTopology& topology() const { return *top_; }

 private:
  BusNetwork* net_;
  std::vector<std::size_t> device_bus_;
  const BusTopology* top_ = nullptr;
};

}  // namespace ibrsim
