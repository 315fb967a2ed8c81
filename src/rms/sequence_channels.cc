#include "rms/sequence_channels.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include <fmt/format.h>

#include "core/complex.h"
#include "devices/gfl_converter/gfl_converter.h"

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
  base_.assign(d.all.size(), 1.0);
  for (std::size_t i = 0; i < d.all.size(); ++i)
    for (const GflConverter* c : d.converters)
      if (c == d.all[i].get()) base_[i] = c->params().s_mva / s.base.s_base_mva;
}

void RmsSequenceChannels::put_device(std::size_t i, const Device& dev, Complex v1, Complex v2,
                                     Complex v0, Complex i1, std::optional<Complex> i2_source,
                                     std::vector<double>& row) const {
  double* out = row.data() + layout_->sequence_column(i);
  // A source's own I2; a passive device's from its admittance (injected: −Y·V).
  const Complex i2 = i2_source ? *i2_source : -dev.rms_negative_sequence_admittance() * v2;
  const Complex i0 = -dev.rms_zero_sequence_admittance() * v0;
  double peak = 0.0;
  for (const Complex& ph : phases_of_sequences(i0, i1, i2)) peak = std::max(peak, std::abs(ph));
  out[0] = std::abs(v1);
  out[1] = std::abs(v2);
  out[2] = std::abs(v0);
  out[3] = std::abs(i1) / base_[i];
  out[4] = std::abs(i2) / base_[i];
  out[5] = peak / base_[i];
  out[6] = sequence_lead_deg(i2, v2);
}

void RmsSequenceChannels::fill(const RmsModel& model, double t, const double* y,
                               std::vector<double>& row) {
  const std::vector<Complex> inj = model.device_injections(t, y);
  std::vector<Complex> current(net_->size(), 0.0);
  for (std::size_t i = 0; i < devices_; ++i) current[net_->port_of_device(i)] += inj[i];
  if (model.negative_sequence()) {
    fill_with_sources(model, t, y, inj, std::move(current), row);
    return;
  }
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
    const auto [v_th, z_th] = fault_thevenin(f, active, tripped, current);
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
    const Device& dev = *model.devices().all[i];
    const std::size_t bus = dev.bus();
    const Complex v2 = eq   ? negative_sequence_voltage(*eq, sol, bus)
                       : oc ? negative_sequence_voltage(*oc, oc_sol, bus)
                            : Complex(0.0);
    const Complex v0 = eq   ? zero_sequence_voltage(*eq, sol, bus)
                       : oc ? zero_sequence_voltage(*oc, oc_sol, bus)
                            : Complex(0.0);
    put_device(i, dev, model.device_voltage(i, y), v2, v0, inj[i], std::nullopt, row);
  }
}

std::pair<Complex, Complex> RmsSequenceChannels::fault_thevenin(
    std::size_t f, const std::vector<bool>& active, const std::vector<bool>& tripped,
    const std::vector<Complex>& current) const {
  std::vector<bool> others = active;
  others[f] = false;
  const PortEquivalent& e = net_->equivalent(others, tripped);
  const auto p = static_cast<Eigen::Index>(net_->port_of_device(devices_ + f));
  Complex v_th = e.u_open(p);
  for (std::size_t q = 0; q < current.size(); ++q)
    v_th += e.z(p, static_cast<Eigen::Index>(q)) * current[q];
  return {v_th, e.z(p, p)};
}

void RmsSequenceChannels::fill_with_sources(const RmsModel& model, double t, const double* y,
                                            const std::vector<Complex>& inj,
                                            std::vector<Complex> current,
                                            std::vector<double>& row) {
  const NegativeSequenceRows& neg = *model.negative_sequence();
  const std::vector<Complex> i2 = model.negative_sequence_currents(t, y);
  // The sources' injection through the unbalanced fault or the open conductor, at its ports.
  for (const auto& [bus, c] : model.fault_injection(i2))
    for (std::size_t p = 0; p < net_->size(); ++p)
      if (net_->bus_of_port(p) == bus) {
        current[p] += c;
        break;
      }
  const FaultSequenceEquivalent* eq = neg.unbalanced();
  const NegativeSequenceRows::Solution sol = neg.solution(y, i2.data());
  const std::vector<bool>& active = model.faults();
  for (std::size_t f = 0; f < s_->faults.size(); ++f) {
    const FaultParams& fp = s_->faults[f];
    if (!layout_->has_fault_column(f)) continue;  // an open conductor
    double* out = row.data() + layout_->fault_column(f);
    out[0] = out[1] = out[2] = 0.0;
    if (!active[f]) continue;
    if (!fp.balanced()) {
      if (eq->zero.open && fp.grounded()) no_zero_path_[f] = true;
      for (int k = 0; k < 3; ++k) out[k] = std::abs(sol.fault.i_abc[static_cast<std::size_t>(k)]);
      continue;
    }
    const auto [v_th, z_th] = fault_thevenin(f, active, model.tripped(), current);
    out[0] = out[1] = out[2] = std::abs(v_th / (z_th + fp.z_pu));
  }
  for (std::size_t i = 0; i < devices_; ++i) {
    const Device& dev = *model.devices().all[i];
    const std::size_t bus = dev.bus();
    const std::optional<std::size_t> m = neg.source_of_device(i);
    put_device(i, dev, model.device_voltage(i, y),
               neg.negative_sequence_voltage_at(bus, sol, i2.data()),
               neg.zero_sequence_voltage_at(bus, sol), inj[i],
               m ? std::optional<Complex>(i2[*m]) : std::nullopt, row);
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
    if (no_zero_path_[f]) notes.push_back(no_zero_sequence_path_note(*s_, f));
  return notes;
}

}  // namespace ibrsim
