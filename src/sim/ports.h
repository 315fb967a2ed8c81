// The network as the dynamic engines and the steady state see it: reduced to the buses where
// devices inject current (the ports), one Kron-reduced equivalent per topology (applied faults,
// tripped branches), cached.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "core/error.h"
#include "io/scenario.h"
#include "network/sequence_network.h"
#include "network/thevenin.h"

namespace ibrsim {

class DeviceSet;

// The devices' admittances in the negative- and zero-sequence networks, by bus
// (Device::rms_negative_sequence_admittance, at their operating points).
DeviceSequenceShunts device_sequence_shunts(const DeviceSet& d, std::size_t buses);

// An unbalanced fault's connection in the sequence networks (SPEC.md §2b).
UnbalancedFaultShape fault_shape(const FaultParams& f);
// Where the negative-sequence sources couple into the positive-sequence network, the ports that
// coupling and its channels need: the buses of the unbalanced shunt faults in fault order, then
// both ends (from bus F, to bus T) of every open conductor's branch in fault order.
std::vector<std::size_t> negative_sequence_coupling_buses(const Scenario& s);
// The note of a grounded unbalanced fault (fault index f) whose bus has no zero-sequence path to
// ground: both engines say it (the RMS engine where its sequence network is open, the EMT engine
// from the pre-fault topology with the devices' zero-sequence shunts, zero_sequence_open).
std::string no_zero_sequence_path_note(const Scenario& s, std::size_t f);
// Whether fault f is grounded and unbalanced and its bus has no zero-sequence path to ground in
// the scenario's network (no branch tripped) with the devices' shunts `seq`.
bool zero_sequence_open(const Scenario& s, std::size_t f, const DeviceSequenceShunts& seq);

// Refuses (InputError on the later fault's type, exit 2) two unbalanced faults applied at the
// same time: their sequence networks couple at two buses and cannot be reduced one at a time.
void require_one_unbalanced_fault_at_a_time(const Scenario& s);

// A topology of the run: the applied faults as shunts, the branches opened by the tripped
// faults' protection, and the applied faults' names (for messages). An applied unbalanced fault
// is its positive-sequence shunt Z_f1 (network/sequence_network.h), from the sequence networks
// of the same topology with the devices' shunts `seq`; `unbalanced` keeps its equivalent (the
// transfer impedances of its bus). A balanced fault is today's shunt, byte for byte.
struct FaultedTopology {
  std::vector<Shunt> extra;
  std::vector<std::size_t> open;
  std::string names;
  std::optional<FaultSequenceEquivalent> unbalanced;
  std::size_t unbalanced_fault = 0;  // its index in Scenario::faults
  // An applied open conductor (an unbalanced fault too, of a branch not tripped): its break's
  // sequence equivalent, and the positive-sequence network with the break (with_break: one bus
  // more than the scenario's, the branch's from end moved to it, Z_s1 from its from bus).
  std::optional<BreakSequenceEquivalent> open_conductor;
  std::optional<Network> network;
};
// Throws InputError when two unbalanced faults are applied, or when the sequence networks of
// the topology cannot be solved. `seq` may be null only when no unbalanced fault is applied.
FaultedTopology faulted_topology(const Scenario& s, const std::vector<bool>& active,
                                 const std::vector<bool>& tripped,
                                 const DeviceSequenceShunts* seq = nullptr);
// Builds a topology's network form with `build(network, extra shunts)`; an InputError from it is
// rethrown naming the scenario file and the faults.
template <class Build>
auto build_topology(const Scenario& s, const FaultedTopology& t, const Build& build) {
  try {
    const Network& net = t.network ? *t.network : s.network;
    return t.open.empty() ? build(net, t.extra) : build(without_branches(net, t.open), t.extra);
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
  // The applied unbalanced fault's sequence equivalent in that topology (nullptr: none).
  const FaultSequenceEquivalent* unbalanced(const std::vector<bool>& active,
                                            const std::vector<bool>& tripped = {});
  // The applied open conductor's break in that topology (nullptr: none).
  const BreakSequenceEquivalent* open_conductor(const std::vector<bool>& active,
                                                const std::vector<bool>& tripped = {});

  // The devices' sequence shunts at their operating points: needed before any topology with an
  // unbalanced fault (after the steady state, which is pre-fault).
  void set_device_sequence(DeviceSequenceShunts seq) { seq_ = std::move(seq); }

 private:
  struct Entry {
    PortEquivalent eq;
    std::optional<FaultSequenceEquivalent> unbalanced;
    std::optional<BreakSequenceEquivalent> open_conductor;
  };
  const Entry& entry(const std::vector<bool>& active, const std::vector<bool>& tripped);

  const Scenario* scenario_;
  std::size_t fault_count_;
  std::vector<std::size_t> buses_;
  std::vector<std::size_t> device_port_;
  std::optional<DeviceSequenceShunts> seq_;
  std::map<std::pair<std::vector<bool>, std::vector<bool>>, Entry> cache_;
};

}  // namespace ibrsim
