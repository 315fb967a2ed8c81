#include "api/reports.h"

#include <fmt/format.h>

#include "core/error.h"

namespace ibrsim {

nlohmann::json simulation_summary(const Scenario& s, const SimulationResult& r) {
  nlohmann::json j = r.summary;
  j["scenario"] = s.name;
  j["converter"] = r.converter;
  if (!r.converter.empty())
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
  j["probes_per_round"] = r.probes;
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

namespace {

const char* bus_type_name(PfBusType t) {
  switch (t) {
    case PfBusType::kPQ:
      return "PQ";
    case PfBusType::kPV:
      return "PV";
    case PfBusType::kSlack:
      return "slack";
    case PfBusType::kIsolated:
      return "isolated";
  }
  return "?";
}

struct PowerTotals {
  double gen_p = 0.0, gen_q = 0.0, load_p = 0.0, load_q = 0.0, shunt_p = 0.0, shunt_q = 0.0;
};

PowerTotals power_totals(const PowerFlowStudy& s) {
  PowerTotals t;
  const auto& c = s.system;
  const auto& r = s.result;
  for (std::size_t g = 0; g < c.generators.size(); ++g) {
    t.gen_p += r.gen_p_mw[g];
    t.gen_q += r.gen_q_mvar[g];
  }
  for (std::size_t i = 0; i < c.buses.size(); ++i) {
    if (r.bus_types[i] == PfBusType::kIsolated) continue;
    const auto& b = c.buses[i];
    const double v2 = r.vm_pu[i] * r.vm_pu[i];
    t.load_p += b.pd_mw;
    t.load_q += b.qd_mvar;
    t.shunt_p += b.gs_mw * v2;     // consumed
    t.shunt_q += -b.bs_mvar * v2;  // consumed (a capacitor's is negative)
  }
  return t;
}

}  // namespace

nlohmann::json powerflow_report(const PowerFlowStudy& s) {
  const PowerFlowOptions& opt = s.options;
  const auto& c = s.system;
  const auto& r = s.result;
  nlohmann::json j;
  j["case"] = c.file;
  j["base_mva"] = c.base_mva;
  j["converged"] = r.converged;
  j["iterations"] = r.iterations;
  j["q_limit_rounds"] = r.q_limit_rounds;
  j["tolerance_pu"] = opt.tolerance_pu;
  j["max_mismatch_pu"] = r.max_mismatch_pu;
  j["max_mismatch_bus"] = c.buses.empty() ? 0 : c.buses[r.max_mismatch_bus].id;
  j["max_mismatch_kind"] = r.max_mismatch_is_q ? "Q" : "P";
  j["flat_start"] = opt.flat_start;
  j["q_limits"] = opt.enforce_q_limits;
  if (!r.converged) j["failure"] = r.failure;
  nlohmann::json buses = nlohmann::json::array();
  for (std::size_t i = 0; i < c.buses.size(); ++i)
    buses.push_back({{"id", c.buses[i].id},
                     {"type", bus_type_name(r.bus_types[i])},
                     {"vm_pu", r.vm_pu[i]},
                     {"va_deg", r.va_deg[i]},
                     {"pd_mw", c.buses[i].pd_mw},
                     {"qd_mvar", c.buses[i].qd_mvar}});
  j["buses"] = std::move(buses);
  nlohmann::json gens = nlohmann::json::array();
  for (std::size_t g = 0; g < c.generators.size(); ++g)
    gens.push_back({{"bus", c.buses[c.generators[g].bus].id},
                    {"p_mw", r.gen_p_mw[g]},
                    {"q_mvar", r.gen_q_mvar[g]},
                    {"in_service", c.generators[g].in_service},
                    {"at_q_limit", static_cast<bool>(r.gen_at_q_limit[g])}});
  j["generators"] = std::move(gens);
  nlohmann::json branches = nlohmann::json::array();
  for (std::size_t b = 0; b < c.branches.size(); ++b) {
    const auto& f = r.branch_flows[b];
    branches.push_back({{"from", c.buses[c.branches[b].from].id},
                        {"to", c.buses[c.branches[b].to].id},
                        {"in_service", c.branches[b].in_service},
                        {"p_from_mw", f.p_from_mw},
                        {"q_from_mvar", f.q_from_mvar},
                        {"p_to_mw", f.p_to_mw},
                        {"q_to_mvar", f.q_to_mvar}});
  }
  j["branches"] = std::move(branches);
  const PowerTotals t = power_totals(s);
  j["totals"] = {{"generation_mw", t.gen_p}, {"generation_mvar", t.gen_q},
                 {"load_mw", t.load_p},      {"load_mvar", t.load_q},
                 {"shunt_mw", t.shunt_p},    {"shunt_mvar", t.shunt_q},
                 {"loss_mw", r.loss_mw},     {"loss_mvar", r.loss_mvar}};
  j["notes"] = r.notes;
  return j;
}

std::string powerflow_text(const PowerFlowStudy& s) {
  const PowerFlowOptions& opt = s.options;
  const auto& c = s.system;
  const auto& r = s.result;
  std::string out;
  out += fmt::format("power flow of {} ({} buses, {} generators, {} branches, {} MVA base)\n",
                     c.file, c.buses.size(), c.generators.size(), c.branches.size(), c.base_mva);
  out += fmt::format(
      "  {} in {} Newton iterations{}; largest mismatch {:.2e} pu ({}) at bus {} "
      "(tolerance {:.0e})\n",
      r.converged ? "converged" : "NOT CONVERGED", r.iterations,
      r.q_limit_rounds ? fmt::format(" ({} Q-limit rounds)", r.q_limit_rounds)
                       : std::string(opt.enforce_q_limits ? "" : ", Q limits off"),
      r.max_mismatch_pu, r.max_mismatch_is_q ? "Q" : "P",
      c.buses.empty() ? 0 : c.buses[r.max_mismatch_bus].id, opt.tolerance_pu);
  if (!r.converged) out += "  " + r.failure + "\n";
  for (const auto& n : r.notes) out += "  note: " + n + "\n";
  const PowerTotals t = power_totals(s);
  out += fmt::format(
      "  generation {:.3f} MW {:.3f} MVAr; load {:.3f} MW {:.3f} MVAr; shunts {:.3f} MW {:.3f} "
      "MVAr\n  losses {:.3f} MW, {:.3f} MVAr in series reactances, {:.3f} MVAr of line "
      "charging\n\n",
      t.gen_p, t.gen_q, t.load_p, t.load_q, t.shunt_p, t.shunt_q, r.loss_mw, r.series_loss_mvar,
      r.charging_mvar);
  std::vector<double> pg(c.buses.size(), 0.0), qg(c.buses.size(), 0.0);
  std::vector<bool> has_gen(c.buses.size(), false);
  for (std::size_t g = 0; g < c.generators.size(); ++g) {
    if (!c.generators[g].in_service) continue;
    pg[c.generators[g].bus] += r.gen_p_mw[g];
    qg[c.generators[g].bus] += r.gen_q_mvar[g];
    has_gen[c.generators[g].bus] = true;
  }
  out += "    bus  type     Vm (pu)   Va (deg)    Pg (MW)  Qg (MVAr)    Pd (MW)  Qd (MVAr)\n";
  for (std::size_t i = 0; i < c.buses.size(); ++i) {
    const auto& b = c.buses[i];
    out += fmt::format("{:7d}  {:<8} {:7.5f} {:10.5f} {:>10} {:>10} {:10.3f} {:10.3f}\n", b.id,
                       bus_type_name(r.bus_types[i]), r.vm_pu[i], r.va_deg[i],
                       has_gen[i] ? fmt::format("{:.3f}", pg[i]) : "-",
                       has_gen[i] ? fmt::format("{:.3f}", qg[i]) : "-", b.pd_mw, b.qd_mvar);
  }
  out += "\n   from      to    P from (MW) Q from (MVAr)    P to (MW)  Q to (MVAr)   loss (MW)\n";
  for (std::size_t k = 0; k < c.branches.size(); ++k) {
    const auto& br = c.branches[k];
    const auto& f = r.branch_flows[k];
    if (!br.in_service) {
      out += fmt::format("{:7d} {:7d}    out of service\n", c.buses[br.from].id, c.buses[br.to].id);
      continue;
    }
    out += fmt::format("{:7d} {:7d} {:14.3f} {:13.3f} {:12.3f} {:12.3f} {:11.4f}\n",
                       c.buses[br.from].id, c.buses[br.to].id, f.p_from_mw, f.q_from_mvar,
                       f.p_to_mw, f.q_to_mvar, f.p_from_mw + f.p_to_mw);
  }
  return out;
}

}  // namespace ibrsim
