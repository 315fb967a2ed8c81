#include "rms/rms_setup.h"

#include <algorithm>

#include "rms/grouped_jacobian.h"
#include "rms/sparse_jacobian.h"

namespace ibrsim {

RmsNetwork set_up_rms_network(const Scenario& s, DeviceSet& devices) {
  RmsNetwork net;
  if (uses_bus_formulation(s)) {
    net.buses = std::make_unique<BusNetwork>(s);
    net.ss = solve_steady_state(devices, *net.buses);
    net.buses->set_device_sequence(device_sequence_shunts(devices, s.network.buses.size()));
    net.rows = std::make_unique<BusRows>(*net.buses, devices.buses());
  } else {
    net.ports = std::make_unique<PortNetwork>(s, devices.buses());
    net.ss = solve_steady_state(devices, *net.ports);
    net.ports->set_device_sequence(device_sequence_shunts(devices, s.network.buses.size()));
    net.rows = std::make_unique<PortRows>(*net.ports);
  }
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
