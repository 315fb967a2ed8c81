#include "sim/ports.h"

#include <algorithm>

#include <fmt/format.h>

#include "core/error.h"
#include "sim/device_set.h"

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

DeviceSequenceShunts device_sequence_shunts(const DeviceSet& d, std::size_t buses) {
  DeviceSequenceShunts out;
  out.y2.assign(buses, 0.0);
  out.y0.assign(buses, 0.0);
  for (const auto& dev : d.all) {
    out.y2[dev->bus()] += dev->rms_negative_sequence_admittance();
    out.y0[dev->bus()] += dev->rms_zero_sequence_admittance();
  }
  return out;
}

UnbalancedFaultShape fault_shape(const FaultParams& f) {
  using Kind = UnbalancedFaultShape::Kind;
  UnbalancedFaultShape shape;
  shape.z = f.z_pu;
  shape.z_g = f.grounded() ? f.z_ground_pu : Complex(0.0);
  switch (f.type) {
    case FaultType::kAg:
    case FaultType::kBg:
    case FaultType::kCg:
      shape.kind = Kind::kLineToGround;
      break;
    case FaultType::kAb:
    case FaultType::kBc:
    case FaultType::kCa:
      shape.kind = Kind::kLineToLine;
      break;
    default:
      shape.kind = Kind::kTwoLinesToGround;
  }
  // The symmetric phase: the faulted one of a line-to-ground fault, the healthy one else.
  switch (f.type) {
    case FaultType::kBg:
    case FaultType::kCa:
    case FaultType::kCag:
      shape.phase = 1;
      break;
    case FaultType::kCg:
    case FaultType::kAb:
    case FaultType::kAbg:
      shape.phase = 2;
      break;
    default:
      shape.phase = 0;
  }
  return shape;
}

std::string no_zero_sequence_path_note(const Scenario& s, std::size_t f) {
  const FaultParams& fp = s.faults[f];
  return fmt::format(
      "fault {} ({}) at bus '{}': no zero-sequence path (an island without ground in the zero "
      "sequence, Z0 infinite): no current flows to ground (a line-to-ground fault draws none), "
      "and the island's neutral shifts (u0_pu)",
      fp.name, fp.type_name(), s.network.buses[fp.bus].name);
}

bool zero_sequence_open(const Scenario& s, std::size_t f, const DeviceSequenceShunts& seq) {
  const FaultParams& fp = s.faults[f];
  if (fp.balanced() || fp.open_conductor() || !fp.grounded()) return false;
  return sequence_column(s.network, Sequence::kZero, fp.bus, seq).open;
}

std::vector<std::size_t> negative_sequence_coupling_buses(const Scenario& s) {
  std::vector<std::size_t> buses;
  for (const FaultParams& f : s.faults)
    if (!f.balanced() && !f.open_conductor()) buses.push_back(f.bus);
  for (const FaultParams& f : s.faults)
    if (f.open_conductor()) {
      buses.push_back(f.bus);
      buses.push_back(s.network.branches[f.branch].to);
    }
  return buses;
}

namespace {
// An applied open conductor in topology t (the other faults' shunts neg, zero in the other
// sequences): the break's sequence equivalent and the positive-sequence network with Z_s1 at
// the break. A branch the protection has opened has no break left.
void apply_open_conductor(const Scenario& s, const FaultParams& fp, const DeviceSequenceShunts& seq,
                          const std::vector<Shunt>& neg, const std::vector<Shunt>& zero,
                          FaultedTopology& t) {
  if (std::find(t.open.begin(), t.open.end(), fp.branch) != t.open.end()) return;
  const auto ph = fp.phases();
  OpenConductorShape shape;
  shape.two_poles = std::count(ph.begin(), ph.end(), true) == 2;
  for (int k = 0; k < 3; ++k)
    if (ph[static_cast<std::size_t>(k)] != shape.two_poles) shape.phase = k;
  const Network broken = without_branches(with_break(s.network, fp.branch, std::nullopt), t.open);
  t.open_conductor =
      break_sequence_equivalent(broken, fp.bus, s.network.buses.size(), shape, seq, neg, zero);
  t.network = with_break(s.network, fp.branch, t.open_conductor->z_s1);
}
InputError two_unbalanced(const FaultParams& f, const FaultParams& g) {
  return InputError(g.type_where, "fault." + g.name + ".type",
                    fmt::format("the unbalanced faults '{}' ({}) and '{}' ({}) are applied at the "
                                "same time: the RMS engine reduces one unbalanced fault at a time "
                                "to its positive-sequence shunt, and two couple the sequence "
                                "networks at two buses (not represented); separate them in time, "
                                "or simulate them with --engine emt",
                                f.name, f.type_name(), g.name, g.type_name()));
}
}  // namespace

void require_one_unbalanced_fault_at_a_time(const Scenario& s) {
  for (std::size_t i = 0; i < s.faults.size(); ++i)
    for (std::size_t j = i + 1; j < s.faults.size(); ++j) {
      const FaultParams &f = s.faults[i], &g = s.faults[j];
      if (f.balanced() || g.balanced()) continue;
      if (f.start_s < g.clearing_s() && g.start_s < f.clearing_s()) throw two_unbalanced(f, g);
    }
}

FaultedTopology faulted_topology(const Scenario& s, const std::vector<bool>& active,
                                 const std::vector<bool>& tripped,
                                 const DeviceSequenceShunts* seq) {
  FaultedTopology t;
  std::optional<std::size_t> unbalanced;
  std::vector<Shunt> neg, zero;  // the applied three-phase faults in the other sequences
  for (std::size_t f = 0; f < active.size(); ++f) {
    const FaultParams& fp = s.faults[f];
    if (active[f]) {
      if (fp.balanced()) {
        t.extra.push_back(fp.as_shunt());
        neg.push_back(fp.as_shunt());
        zero.push_back({fp.as_shunt().name, fp.bus, fp.z_pu + 3.0 * fp.z_ground_pu});
      } else {
        if (unbalanced) throw two_unbalanced(s.faults[*unbalanced], fp);
        unbalanced = f;
      }
      t.names += (t.names.empty() ? "" : ", ") + fp.name;
    }
    if (f < tripped.size() && tripped[f])
      t.open.insert(t.open.end(), fp.trip_branches.begin(), fp.trip_branches.end());
  }
  if (!unbalanced) return t;
  IBRSIM_CHECK(seq != nullptr, "an unbalanced topology without the devices' sequence shunts");
  const FaultParams& fp = s.faults[*unbalanced];
  t.unbalanced_fault = *unbalanced;
  try {
    if (fp.open_conductor()) {
      apply_open_conductor(s, fp, *seq, neg, zero, t);
      return t;
    }
    const Network net = t.open.empty() ? s.network : without_branches(s.network, t.open);
    t.unbalanced = fault_sequence_equivalent(net, fp.bus, fault_shape(fp), *seq, neg, zero);
  } catch (const InputError& e) {
    throw InputError({s.file, 0, {}}, "",
                     fmt::format("network with fault(s) [{}] applied{}: {}", t.names,
                                 t.open.empty() ? "" : " and tripped branches open", e.message()));
  }
  // Its positive-sequence shunt, in the faults' order; none when it draws no current.
  if (t.unbalanced->z_f1)
    t.extra.push_back(
        {"fault " + fp.name + " (positive-sequence shunt)", fp.bus, *t.unbalanced->z_f1});
  return t;
}

const PortNetwork::Entry& PortNetwork::entry(const std::vector<bool>& active,
                                             const std::vector<bool>& tripped) {
  std::vector<bool> trip = tripped;
  trip.resize(scenario_->faults.size(), false);
  const auto key = std::pair{active, trip};
  auto it = cache_.find(key);
  if (it != cache_.end()) return it->second;
  FaultedTopology t = faulted_topology(*scenario_, active, trip, seq_ ? &*seq_ : nullptr);
  Entry e{build_topology(*scenario_, t,
                         [&](const Network& net, const std::vector<Shunt>& extra) {
                           return reduce_to_ports(net, buses_, extra);
                         }),
          std::move(t.unbalanced), std::move(t.open_conductor)};
  return cache_.emplace(key, std::move(e)).first->second;
}

const PortEquivalent& PortNetwork::equivalent(const std::vector<bool>& active,
                                              const std::vector<bool>& tripped) {
  return entry(active, tripped).eq;
}

const FaultSequenceEquivalent* PortNetwork::unbalanced(const std::vector<bool>& active,
                                                       const std::vector<bool>& tripped) {
  const Entry& e = entry(active, tripped);
  return e.unbalanced ? &*e.unbalanced : nullptr;
}

const BreakSequenceEquivalent* PortNetwork::open_conductor(const std::vector<bool>& active,
                                                           const std::vector<bool>& tripped) {
  const Entry& e = entry(active, tripped);
  return e.open_conductor ? &*e.open_conductor : nullptr;
}

}  // namespace ibrsim
