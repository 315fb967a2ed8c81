#include "studies/simulate.h"

#include <fmt/format.h>

#include "core/error.h"
#include "emt/emt_engine.h"
#include "rms/rms_engine.h"

namespace ibrsim {

void check_engine_name(const std::string& engine, const std::string& option) {
  if (engine != "rms" && engine != "emt")
    throw InputError({}, option,
                     fmt::format("engine \"{}\" is not available; available: rms, emt", engine));
}

SimulationResult simulate(const Scenario& s, const SimulateOptions& o, const std::string& option) {
  s.require_dynamic("simulate");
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
