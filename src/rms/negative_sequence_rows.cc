#include "rms/negative_sequence_rows.h"

#include <algorithm>

#include <fmt/format.h>

#include "core/error.h"
#include "sim/ports.h"

namespace ibrsim {

NegativeSequenceRows::NegativeSequenceRows(const Scenario& s, const DeviceSet& d,
                                           std::vector<std::size_t> sources, const NetworkRows& net)
    : s_(&s),
      net_(&net),
      sources_(std::move(sources)),
      shunts_(device_sequence_shunts(d, s.network.buses.size())) {
  for (std::size_t i : sources_) source_bus_.push_back(d.all[i]->bus());
  for (std::size_t bus : negative_sequence_coupling_buses(s)) {
    const std::optional<std::size_t> node = net.node_of_bus(bus);
    IBRSIM_CHECK(node.has_value(), "an unbalanced fault's bus is not a node of the network rows");
    if (std::find(fault_nodes_.begin(), fault_nodes_.end(), *node) == fault_nodes_.end())
      fault_nodes_.push_back(*node);
  }
  set_topology(std::vector<bool>(s.faults.size(), false), {});
}

std::optional<std::size_t> NegativeSequenceRows::source_of_device(std::size_t i) const {
  const auto it = std::find(sources_.begin(), sources_.end(), i);
  if (it == sources_.end()) return std::nullopt;
  return static_cast<std::size_t>(it - sources_.begin());
}

NegativeSequenceRows::Topology NegativeSequenceRows::build(const std::vector<bool>& active,
                                                           const std::vector<bool>& tripped) const {
  FaultedTopology ft = faulted_topology(*s_, active, tripped, &shunts_);
  // With an open conductor, the network with its break open (F' a bus of its own, last).
  const Network with_f =
      ft.open_conductor
          ? with_break(s_->network, s_->faults[ft.unbalanced_fault].branch, std::nullopt)
          : s_->network;
  const Network net = ft.open.empty() ? with_f : without_branches(with_f, ft.open);
  // The balanced faults applied are shunts z in the negative sequence too.
  std::vector<Shunt> neg;
  for (std::size_t f = 0; f < active.size(); ++f)
    if (active[f] && s_->faults[f].balanced()) neg.push_back(s_->faults[f].as_shunt());
  Topology t;
  for (std::size_t j = 0; j < sources_.size(); ++j) {
    SequenceColumn c = sequence_column(net, Sequence::kNegative, source_bus_[j], shunts_, neg);
    if (c.open)
      throw InputError({s_->file, 0, {}}, "",
                       fmt::format("bus '{}' of a negative-sequence current source has no "
                                   "negative-sequence path to ground{}: its current cannot flow",
                                   s_->network.buses[source_bus_[j]].name,
                                   ft.names.empty() ? "" : " with fault(s) [" + ft.names + "]"));
    t.z2.push_back(std::move(c.z));
  }
  if (ft.unbalanced) {
    t.fault_node = net_->node_of_bus(ft.unbalanced->bus);
    IBRSIM_CHECK(t.fault_node.has_value(), "the unbalanced fault's bus is not a node");
    t.fault = std::move(ft.unbalanced);
    t.injection_nodes = {*t.fault_node};
  }
  if (ft.open_conductor) {
    t.oc_branch = &s_->network.branches[s_->faults[ft.unbalanced_fault].branch];
    const std::optional<std::size_t> from = net_->node_of_bus(ft.open_conductor->from),
                                     to = net_->node_of_bus(t.oc_branch->to);
    IBRSIM_CHECK(from && to, "an open conductor's branch ends are not nodes");
    t.oc_from = *from;
    t.oc_to = *to;
    t.oc_g = open_conductor_injection_pair(*t.oc_branch, *ft.open_conductor);
    t.oc = std::move(ft.open_conductor);
    t.injection_nodes = {t.oc_from, t.oc_to};
  }
  return t;
}

void NegativeSequenceRows::set_topology(const std::vector<bool>& active,
                                        const std::vector<bool>& tripped) {
  std::vector<bool> trip = tripped;
  trip.resize(s_->faults.size(), false);
  const auto key = std::pair{active, trip};
  auto it = cache_.find(key);
  if (it == cache_.end()) it = cache_.emplace(key, build(active, trip)).first;
  top_ = &it->second;
}

Complex NegativeSequenceRows::e2(const Topology& t, const Complex* i2) const {
  Complex e = 0.0;
  if (t.fault)
    for (std::size_t j = 0; j < sources_.size(); ++j) e += t.z2[j][t.fault->bus] * i2[j];
  if (t.oc)  // across the break, V(F) − V(F')
    for (std::size_t j = 0; j < sources_.size(); ++j)
      e += (t.z2[j][t.oc->from] - t.z2[j][t.oc->internal]) * i2[j];
  return e;
}

void NegativeSequenceRows::add_fault_injection(const Complex* i2, Complex* injected) const {
  if (top_->fault) {
    injected[*top_->fault_node] += fault_source_coupling(*top_->fault) * e2(*top_, i2);
  } else if (top_->oc) {
    const Complex e = e2(*top_, i2);
    injected[top_->oc_from] += top_->oc_g.first * e;
    injected[top_->oc_to] += top_->oc_g.second * e;
  }
}

BreakSequenceSolution NegativeSequenceRows::break_solution(const double* y,
                                                           const Complex* i2) const {
  if (!top_->oc) return {};
  const Complex e = e2(*top_, i2);
  const std::size_t f = top_->oc_from, t = top_->oc_to;
  const BreakPositiveSequence p = break_positive_sequence(
      *top_->oc_branch, top_->oc->z_s1, Complex(y[2 * f], y[2 * f + 1]),
      Complex(y[2 * t], y[2 * t + 1]), -open_conductor_source_coupling(*top_->oc) * e);
  return solve_break_sequences(*top_->oc, p, e);
}

const FaultSequenceEquivalent* NegativeSequenceRows::unbalanced() const {
  return top_->fault ? &*top_->fault : nullptr;
}

FaultSequenceSolution NegativeSequenceRows::fault_solution(const double* y,
                                                           const Complex* i2) const {
  if (!top_->fault) return {};
  const std::size_t n = *top_->fault_node;
  return solve_fault_sequences(*top_->fault, Complex(y[2 * n], y[2 * n + 1]), e2(*top_, i2));
}

Complex NegativeSequenceRows::negative_sequence_voltage_at(std::size_t bus, const Solution& sol,
                                                           const Complex* i2) const {
  Complex v = 0.0;
  for (std::size_t j = 0; j < sources_.size(); ++j) v += top_->z2[j][bus] * i2[j];
  if (top_->fault) v += negative_sequence_voltage(*top_->fault, sol.fault, bus);
  if (top_->oc) v += negative_sequence_voltage(*top_->oc, sol.brk, bus);
  return v;
}

Complex NegativeSequenceRows::zero_sequence_voltage_at(std::size_t bus, const Solution& sol) const {
  if (top_->fault) return zero_sequence_voltage(*top_->fault, sol.fault, bus);
  if (top_->oc) return zero_sequence_voltage(*top_->oc, sol.brk, bus);
  return 0.0;
}

void NegativeSequenceRows::residual(const double* y, const double* v2, const Complex* i2,
                                    double* r) const {
  const Solution sol = solution(y, i2);
  for (std::size_t m = 0; m < sources_.size(); ++m) {
    const Complex v = negative_sequence_voltage_at(source_bus_[m], sol, i2);
    r[2 * m] = v2[2 * m] - v.real();
    r[2 * m + 1] = v2[2 * m + 1] - v.imag();
  }
}

}  // namespace ibrsim
