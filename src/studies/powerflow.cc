#include "studies/powerflow.h"

#include <fmt/format.h>

#include "core/error.h"
#include "io/matpower.h"

namespace ibrsim {

PowerFlowStudy power_flow_study(const std::string& path, const PowerFlowOptions& options) {
  if (!is_matpower_path(path))
    throw InputError({path, 0, ""}, "", "expected a MATPOWER case file (version 2, ending in .m)");
  PowerFlowStudy s;
  s.system = read_matpower_case(path);
  s.result = solve_power_flow(s.system, options);
  return s;
}

void throw_not_converged(const PowerFlowStudy& study) {
  const auto& r = study.result;
  const int bus = study.system.buses.empty() ? 0 : study.system.buses[r.max_mismatch_bus].id;
  throw NumericalError(
      -1.0,
      fmt::format("largest mismatch {:.3e} pu ({}) at bus {}", r.max_mismatch_pu,
                  r.max_mismatch_is_q ? "Q" : "P", bus),
      fmt::format("the power flow of {} did not converge: {}", study.system.file, r.failure));
}

}  // namespace ibrsim
