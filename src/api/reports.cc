#include "api/reports.h"

#include <fmt/format.h>

#include "core/error.h"

namespace ibrsim {

nlohmann::json simulation_summary(const Scenario& s, const SimulationResult& r) {
  nlohmann::json j = r.summary;
  j["scenario"] = s.name;
  j["converter"] = r.converter;
  j["strategy"] = to_string(s.select_converter(r.converter).lvrt.strategy);
  j["t_end_s"] = s.simulation.t_end_s;
  j["events"] = r.events;
  j["warnings"] = r.warnings;
  return j;
}

std::vector<std::vector<double>> domain_boundary_rows(const DomainResult& r) {
  std::vector<std::vector<double>> rows;
  for (std::size_t b = 0; b < r.branches.size(); ++b)
    for (const auto& p : r.branches[b])
      if (p.delta_deg >= r.delta_min_deg && p.delta_deg <= r.delta_max_deg &&
          p.omega_rad_s >= r.omega_min_rad_s && p.omega_rad_s <= r.omega_max_rad_s)
        rows.push_back({p.delta_deg, p.omega_rad_s, static_cast<double>(b)});
  return rows;
}

nlohmann::json domain_report(const Scenario& s, const DomainResult& r, const std::string& method) {
  auto eq_json = [](const std::vector<PlaneEquilibrium>& v) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& e : v) {
      nlohmann::json eig = e.complex_pair
                               ? nlohmann::json({{"real", e.lambda1}, {"complex_pair", true}})
                               : nlohmann::json::array({e.lambda1, e.lambda2});
      out.push_back(
          {{"delta_deg", rad_to_deg(e.delta_rad)}, {"omega_rad_s", 0.0}, {"eigenvalues", eig}});
    }
    return out;
  };
  nlohmann::json j;
  j["scenario"] = s.name;
  j["strategy"] = r.strategy;
  j["method"] = method;
  j["window"] = {{"delta_deg", {r.delta_min_deg, r.delta_max_deg}},
                 {"omega_rad_s", {r.omega_min_rad_s, r.omega_max_rad_s}}};
  j["equilibria"] = {{"stable", eq_json(r.stable)}, {"unstable", eq_json(r.unstable)}};
  if (r.area_reverse && r.area_grid)
    j["area_fraction"] = {{"reverse", *r.area_reverse}, {"grid", *r.area_grid}};
  else
    j["area_fraction"] = r.area_reverse ? *r.area_reverse : *r.area_grid;
  j["boundary_points"] = domain_boundary_rows(r).size();
  j["step_s"] = r.step_s;
  if (r.area_grid) j["t_max_s"] = r.t_max_s;
  j["notes"] = r.notes;
  return j;
}

nlohmann::json cct_report(const CctResult& r) {
  nlohmann::json j;
  j["cct_s"] = r.cct_s ? nlohmann::json(*r.cct_s) : nlohmann::json(nullptr);
  j["criterion"] = r.criterion;
  j["engine"] = r.engine;
  j["strategy"] = r.strategy;
  j["bracket_s"] = {r.lo_s, r.hi_s};
  j["simulations"] = r.simulations;
  if (!r.message.empty()) j["message"] = r.message;
  if (!r.failed_runs.empty()) j["failed_runs"] = r.failed_runs;
  return j;
}

DomainMethod parse_domain_method(const std::string& name, const std::string& option) {
  if (name == "reverse") return DomainMethod::kReverse;
  if (name == "grid") return DomainMethod::kGrid;
  if (name == "both") return DomainMethod::kBoth;
  throw InputError({}, option,
                   fmt::format("unknown method \"{}\"; expected reverse, grid or both", name));
}

}  // namespace ibrsim
