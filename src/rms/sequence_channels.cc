#include "rms/sequence_channels.h"

#include <cmath>

#include <fmt/format.h>

#include "core/complex.h"

namespace ibrsim {

namespace {
// The devices' buses, each fault's bus (an open conductor's from bus), then each open
// conductor's to bus (open_conductor_to_port).
std::vector<std::size_t> device_and_fault_buses(const Scenario& s, const DeviceSet& d) {
  std::vector<std::size_t> buses = d.buses();
  for (const FaultParams& f : s.faults) buses.push_back(f.bus);
  for (const FaultParams& f : s.faults)
    if (f.open_conductor()) buses.push_back(s.network.branches[f.branch].to);
  return buses;
}
}  // namespace

RmsSequenceChannels::RmsSequenceChannels(const Scenario& s, const DeviceSet& d,
                                         const OutputLayout& layout)
    : s_(&s),
      layout_(&layout),
      devices_(d.all.size()),
      net_(std::make_unique<PortNetwork>(s, device_and_fault_buses(s, d))),
      no_zero_path_(s.faults.size(), false) {
  net_->set_device_sequence(device_sequence_shunts(d, s.network.buses.size()));
}

void RmsSequenceChannels::fill(const RmsModel& model, double t, const double* y,
                               std::vector<double>& row) {
  const std::vector<Complex> inj = model.device_injections(t, y);
  std::vector<Complex> current(net_->size(), 0.0);
  for (std::size_t i = 0; i < devices_; ++i) current[net_->port_of_device(i)] += inj[i];
  const std::vector<bool>& active = model.faults();
  const std::vector<bool>& tripped = model.tripped();
  const FaultSequenceEquivalent* eq = net_->unbalanced(active, tripped);
  FaultSequenceSolution sol;
  const BreakSequenceEquivalent* oc = net_->open_conductor(active, tripped);
  const BreakSequenceSolution oc_sol =
      oc ? open_conductor(current, active, tripped, *oc) : BreakSequenceSolution{};
  for (std::size_t f = 0; f < s_->faults.size(); ++f) {
    const FaultParams& fp = s_->faults[f];
    if (!layout_->has_fault_column(f)) continue;  // an open conductor
    double* out = row.data() + layout_->fault_column(f);
    out[0] = out[1] = out[2] = 0.0;
    if (!active[f]) continue;
    // The network seen from the fault's bus without it, the devices' injections in.
    std::vector<bool> others = active;
    others[f] = false;
    const PortEquivalent& e = net_->equivalent(others, tripped);
    const auto p = static_cast<Eigen::Index>(net_->port_of_device(devices_ + f));
    Complex v_th = e.u_open(p);
    for (std::size_t q = 0; q < current.size(); ++q)
      v_th += e.z(p, static_cast<Eigen::Index>(q)) * current[q];
    const Complex z_th = e.z(p, p);
    if (fp.balanced()) {
      const double i = std::abs(v_th / (z_th + fp.z_pu));
      out[0] = out[1] = out[2] = i;
      continue;
    }
    if (eq->zero.open && fp.grounded()) no_zero_path_[f] = true;
    const Complex i1 = eq->z_f1 ? v_th / (z_th + *eq->z_f1) : Complex(0.0);
    sol = solve_fault_sequences(*eq, v_th - z_th * i1);
    for (int k = 0; k < 3; ++k) out[k] = std::abs(sol.i_abc[static_cast<std::size_t>(k)]);
  }
  for (std::size_t i = 0; i < devices_; ++i) {
    double* out = row.data() + layout_->sequence_column(i);
    const std::size_t bus = model.devices().all[i]->bus();
    out[0] = std::abs(model.device_voltage(i, y));
    out[1] = eq   ? std::abs(negative_sequence_voltage(*eq, sol, bus))
             : oc ? std::abs(negative_sequence_voltage(*oc, oc_sol, bus))
                  : 0.0;
    out[2] = eq   ? std::abs(zero_sequence_voltage(*eq, sol, bus))
             : oc ? std::abs(zero_sequence_voltage(*oc, oc_sol, bus))
                  : 0.0;
  }
}

BreakSequenceSolution RmsSequenceChannels::open_conductor(const std::vector<Complex>& current,
                                                          const std::vector<bool>& active,
                                                          const std::vector<bool>& tripped,
                                                          const BreakSequenceEquivalent& oc) const {
  // The applied open conductor and its ports: its from bus (the fault's), its to bus (after
  // every fault's).
  std::size_t f = 0, j = 0;
  for (std::size_t k = 0; k < s_->faults.size(); ++k)
    if (s_->faults[k].open_conductor()) {
      if (active[k]) {
        f = k;
        break;
      }
      ++j;
    }
  const PortEquivalent& e = net_->equivalent(active, tripped);
  auto voltage = [&](std::size_t port) {
    const auto p = static_cast<Eigen::Index>(port);
    Complex v = e.u_open(p);
    for (std::size_t q = 0; q < current.size(); ++q)
      v += e.z(p, static_cast<Eigen::Index>(q)) * current[q];
    return v;
  };
  const Complex v_from = voltage(net_->port_of_device(devices_ + f));
  const Complex v_to = voltage(net_->port_of_device(devices_ + s_->faults.size() + j));
  return solve_break_sequences(
      oc,
      break_positive_sequence(s_->network.branches[s_->faults[f].branch], oc.z_s1, v_from, v_to));
}

std::vector<std::string> RmsSequenceChannels::notes() const {
  std::vector<std::string> notes;
  std::vector<std::string> defaulted;
  for (const Branch& br : s_->network.branches)
    if (branch_zero_sequence_data(br).defaulted) defaulted.push_back(br.name);
  if (!defaulted.empty()) {
    std::string names;
    for (std::size_t k = 0; k < defaulted.size() && k < 10; ++k)
      names += (k ? ", " : "") + defaulted[k];
    if (defaulted.size() > 10) names += fmt::format(" and {} more", defaulted.size() - 10);
    notes.push_back(
        fmt::format("{} line(s) without zero-sequence data take the defaults z0 = 3·z, b0 = 0.6·b "
                    "(docs/MODEL.md §16): {}",
                    defaulted.size(), names));
  }
  for (std::size_t f = 0; f < s_->faults.size(); ++f)
    if (no_zero_path_[f])
      notes.push_back(fmt::format(
          "fault {} ({}) at bus '{}': no zero-sequence path (an island without ground in the "
          "zero sequence, Z0 infinite): no current flows to ground (a line-to-ground fault draws "
          "none), and the island's neutral shifts (u0_pu)",
          s_->faults[f].name, s_->faults[f].type_name(),
          s_->network.buses[s_->faults[f].bus].name));
  return notes;
}

}  // namespace ibrsim
