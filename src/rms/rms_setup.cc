#include "rms/rms_setup.h"

#include <algorithm>

#include "core/error.h"

#include "rms/grouped_jacobian.h"
#include "rms/sparse_jacobian.h"

namespace ibrsim {

namespace {
// The devices that inject negative-sequence current of their own, in device order.
std::vector<std::size_t> negative_sequence_sources(const DeviceSet& devices) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < devices.all.size(); ++i)
    if (devices.all[i]->rms_negative_sequence_source()) out.push_back(i);
  return out;
}

}  // namespace

RmsNetwork set_up_rms_network(const Scenario& s, DeviceSet& devices) {
  RmsNetwork net;
  std::vector<std::size_t> sources = negative_sequence_sources(devices);
  if (uses_bus_formulation(s)) {
    net.buses = std::make_unique<BusNetwork>(s);
    net.ss = solve_steady_state(devices, *net.buses);
    net.buses->set_device_sequence(device_sequence_shunts(devices, s.network.buses.size()));
    net.rows = std::make_unique<BusRows>(*net.buses, devices.buses());
    if (!sources.empty())
      net.negative =
          std::make_unique<NegativeSequenceRows>(s, devices, std::move(sources), *net.rows);
    return net;
  }
  // With negative-sequence sources the unbalanced faults' buses and both ends of the open
  // conductors' branches are ports too: the sources' coupling through the fault or the break
  // needs the positive-sequence voltage there (rms/negative_sequence_rows.h).
  std::vector<std::size_t> ports = devices.buses();
  if (!sources.empty()) {
    const std::vector<std::size_t> coupling = negative_sequence_coupling_buses(s);
    ports.insert(ports.end(), coupling.begin(), coupling.end());
  }
  net.ports = std::make_unique<PortNetwork>(s, ports);
  net.ss = solve_steady_state(devices, *net.ports);
  net.ports->set_device_sequence(device_sequence_shunts(devices, s.network.buses.size()));
  net.rows = std::make_unique<PortRows>(*net.ports);
  if (!sources.empty())
    net.negative =
        std::make_unique<NegativeSequenceRows>(s, devices, std::move(sources), *net.rows);
  return net;
}

std::unique_ptr<JacobianPiece> make_jacobian_piece(RmsModel& model, const RmsNetwork& net,
                                                   double rtol, double atol) {
  if (!net.buses) return std::make_unique<GroupedDenseJacobian>(model, rtol, atol);
  auto sparse = std::make_unique<SparseBusJacobian>(model, static_cast<const BusRows&>(*net.rows),
                                                    rtol, atol);
  SparseBusJacobian* j = sparse.get();
  model.set_newton_step([j](double t, const std::vector<double>& y, const std::vector<int>& alg,
                            const Eigen::VectorXd& fa) { return j->newton_step(t, y, alg, fa); });
  return sparse;
}

std::vector<TimeEvent> time_events(const Scenario& s) {
  std::vector<TimeEvent> tev;
  for (std::size_t f = 0; f < s.faults.size(); ++f) {
    tev.push_back({s.faults[f].start_s, f, true});
    if (s.faults[f].clearing_s() < s.simulation.t_end_s)
      tev.push_back({s.faults[f].clearing_s(), f, false});
  }
  std::stable_sort(tev.begin(), tev.end(), [](const auto& a, const auto& b) { return a.t < b.t; });
  return tev;
}

}  // namespace ibrsim
