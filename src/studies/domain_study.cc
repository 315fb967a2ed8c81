#include "studies/domain_study.h"

#include <optional>

#include "sim/device_set.h"
#include "sim/ports.h"
#include "sim/power_flow_init.h"
#include "sim/steady_state.h"

namespace ibrsim {

DomainResult domain_study(const Scenario& scenario, const DomainOptions& o) {
  std::optional<Scenario> initialized;
  const Scenario& s = dynamic_scenario(scenario, initialized, "domain");
  require_balanced(s.faults, "domain takes");
  if (!s.power_system && s.machines.empty()) return stability_domain(s, o);
  Scenario reduced = s;
  reduced.power_system.reset();  // initialised: the network holds the loads as impedances
  if (!s.machines.empty() && s.motors.empty()) {  // with motors the plane refuses at once
    DeviceSet devices = make_devices(s);
    PortNetwork ports(s, devices.buses());
    solve_steady_state(devices, ports);
    add_machines_as_sources(devices, reduced.network);
    reduced.machines.clear();
  }
  DomainResult r = stability_domain(reduced, o);
  if (!s.machines.empty())
    r.notes.push_back(
        "synchronous machines are fixed sources E' behind r_a + jx'_d at their pre-fault "
        "operating point (saliency and their swings neglected)");
  return r;
}

}  // namespace ibrsim
