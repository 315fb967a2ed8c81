#include "rms/bus_channels.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

#include "core/complex.h"

namespace ibrsim {

namespace {
// The devices' buses, the recorded ones, then the unbalanced faults' and the open conductors'
// branch ends (where negative-sequence sources inject through the fault or the break).
std::vector<std::size_t> channel_ports(const DeviceSet& d, const OutputLayout& l,
                                       const std::vector<std::size_t>& fault_buses) {
  std::vector<std::size_t> buses = d.buses();
  buses.insert(buses.end(), l.buses().begin(), l.buses().end());
  buses.insert(buses.end(), fault_buses.begin(), fault_buses.end());
  return buses;
}
}  // namespace

RmsBusChannels::RmsBusChannels(const Scenario& s, const DeviceSet& d, const OutputLayout& layout,
                               const NetworkRows& rows)
    : layout_(&layout), devices_(d.all.size()), fault_buses_(negative_sequence_coupling_buses(s)) {
  if (dynamic_cast<const BusRows*>(&rows)) {
    for (std::size_t bus : layout.buses()) node_.push_back(*rows.node_of_bus(bus));
  } else {
    net_ = std::make_unique<PortNetwork>(s, channel_ports(d, layout, fault_buses_));
    net_->set_device_sequence(device_sequence_shunts(d, s.network.buses.size()));
  }
}

void RmsBusChannels::fill(const RmsModel& model, double t, const double* y,
                          std::vector<double>& row) {
  auto put = [&](std::size_t k, Complex v) {
    row[layout_->bus_column(k)] = std::abs(v);
    row[layout_->bus_column(k) + 1] = rad_to_deg(std::arg(v));
  };
  if (!net_) {
    for (std::size_t k = 0; k < node_.size(); ++k)
      put(k, Complex(y[2 * node_[k]], y[2 * node_[k] + 1]));
    return;
  }
  const std::vector<Complex> inj = model.device_injections(t, y);
  std::vector<Complex> port_current(net_->size(), 0.0);
  for (std::size_t i = 0; i < devices_; ++i) port_current[net_->port_of_device(i)] += inj[i];
  for (const auto& [bus, current] : model.fault_injection(model.negative_sequence_currents(t, y))) {
    // The negative-sequence sources' injection through the unbalanced fault or the break (its
    // buses are ports).
    const auto it = std::find(fault_buses_.begin(), fault_buses_.end(), bus);
    IBRSIM_CHECK(it != fault_buses_.end(), "the unbalanced fault's bus is not a channel port");
    port_current[net_->port_of_device(devices_ + layout_->buses().size() +
                                      static_cast<std::size_t>(it - fault_buses_.begin()))] +=
        current;
  }
  const PortEquivalent& eq = net_->equivalent(model.faults(), model.tripped());
  for (std::size_t k = 0; k < layout_->buses().size(); ++k) {
    const auto p = static_cast<Eigen::Index>(net_->port_of_device(devices_ + k));
    Complex v = eq.u_open(p);
    for (std::size_t q = 0; q < port_current.size(); ++q)
      v += eq.z(p, static_cast<Eigen::Index>(q)) * port_current[q];
    put(k, v);
  }
}

}  // namespace ibrsim
