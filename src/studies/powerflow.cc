#include "studies/powerflow.h"

#include <fmt/format.h>

#include "core/error.h"
#include "io/matpower.h"
#include "sim/power_flow_init.h"

namespace ibrsim {

namespace {

PowerFlowStudy solve(PowerSystemCase c, const PowerFlowOptions& o) {
  PowerFlowStudy s;
  s.system = std::move(c);
  s.options = o;
  s.result = solve_power_flow(s.system, o);
  return s;
}

const PowerSystemCase& power_system_of(const Scenario& s) {
  if (!s.power_system)
    throw InputError({s.file, 0, {}}, "network.matpower",
                     "expected a MATPOWER case file (.m) or a scenario with [network] "
                     "matpower = \"case.m\"");
  return *s.power_system;
}

}  // namespace

PowerFlowStudy power_flow_study(const Scenario& s) {
  if (s.converters.empty() || !s.power_system) return solve(power_system_of(s), s.powerflow);
  ConverterPowerFlow f = power_flow_with_converters(s);
  return {std::move(f.flow_case), s.powerflow, std::move(f.result)};
}

PowerFlowStudy power_flow_study(const std::string& path, const std::vector<std::string>& overrides,
                                const PowerFlowOverrides& given) {
  PowerFlowOptions o;
  PowerSystemCase c;
  if (is_matpower_path(path)) {
    if (!overrides.empty())
      throw InputError({}, option_name(given.naming, "set"),
                       "--set applies to scenario files; edit a case through a scenario with "
                       "[network] matpower (docs/CLI.md)");
    c = read_matpower_case(path);
  } else {
    Scenario s = load_scenario(path, overrides);
    power_system_of(s);
    if (given.flat_start) s.powerflow.flat_start = *given.flat_start;
    if (given.q_limits) s.powerflow.enforce_q_limits = *given.q_limits;
    if (given.tol) s.powerflow.tolerance_pu = *given.tol;
    if (given.max_iter) s.powerflow.max_iterations = *given.max_iter;
    s.powerflow.naming = given.naming;
    return power_flow_study(s);
  }
  if (given.flat_start) o.flat_start = *given.flat_start;
  if (given.q_limits) o.enforce_q_limits = *given.q_limits;
  if (given.tol) o.tolerance_pu = *given.tol;
  if (given.max_iter) o.max_iterations = *given.max_iter;
  o.naming = given.naming;
  return solve(std::move(c), o);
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
