#include "studies/simulate.h"

#include <fmt/format.h>

#include "core/error.h"
#include "emt/emt_engine.h"
#include "rms/rms_engine.h"
#include "sim/power_flow_init.h"

namespace ibrsim {

void check_engine_name(const std::string& engine, const std::string& option) {
  if (engine != "rms" && engine != "emt")
    throw InputError({}, option,
                     fmt::format("engine \"{}\" is not available; available: rms, emt", engine));
}

SimulationResult simulate(const Scenario& scenario, const SimulateOptions& o,
                          const std::string& option) {
  std::optional<Scenario> initialized;
  const Scenario& s = dynamic_scenario(scenario, initialized, "simulate");
  check_engine_name(o.engine, option);
  if (o.engine == "emt") {
    EmtOptions e;
    e.converter = o.converter;
    e.waveforms = o.waveforms;
    e.stop_when = o.stop_when;
    return simulate_emt(s, e);
  }
  RmsOptions r;
  r.converter = o.converter;
  r.stop_when = o.stop_when;
  return simulate_rms(s, r);
}

}  // namespace ibrsim
