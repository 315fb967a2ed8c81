#include "analysis/analyze.h"

#include <cmath>

#include <fmt/format.h>

#include "analysis/coupling.h"
#include "analysis/ideal_converter.h"
#include "core/error.h"
#include "core/text.h"
#include "network/thevenin.h"

namespace ibrsim {

namespace {

using nlohmann::json;

json complex_json(Complex z) {
  return json::array({z.real(), z.imag()});
}
json thevenin_json(const Thevenin& t) {
  return {{"u_pu", complex_json(t.u_pu)}, {"z_pu", complex_json(t.z_pu)}};
}
json range_json(const AngleRange& r) {
  if (r.empty) return "none";
  if (r.full) return "all";
  return json::array({rad_to_deg(r.from_rad), rad_to_deg(r.to_rad)});
}
json point_json(const EquilibriumPoint& e) {
  return {{"u_pu", e.u_pu},
          {"theta_v_deg", rad_to_deg(e.theta_v_rad)},
          {"p_pu", e.p_pu},
          {"q_pu", e.q_pu}};
}

const GflConverterParams& pick_converter(const Scenario& s, const std::string& name) {
  if (s.converters.empty())
    throw InputError({s.file, 0, {}}, "converter", "the scenario has no [converter.NAME] table");
  if (name.empty()) return s.converters.front();
  if (const auto* c = s.find_converter(name)) return *c;
  std::vector<std::string> names;
  for (const auto& c : s.converters) names.push_back(c.name);
  throw InputError(
      {}, "--converter",
      fmt::format("no converter named \"{}\"; the scenario has: {}", name, join(names)));
}

const FaultParams* pick_fault(const Scenario& s, const std::string& name) {
  if (name.empty()) return s.faults.empty() ? nullptr : &s.faults.front();
  if (const auto* f = s.find_fault(name)) return f;
  std::vector<std::string> names;
  for (const auto& f : s.faults) names.push_back(f.name);
  throw InputError({}, "--fault",
                   fmt::format("no fault named \"{}\"; the scenario has: {}", name,
                               names.empty() ? "(none)" : join(names)));
}

Thevenin thevenin_or_input_error(const Scenario& s, std::size_t bus,
                                 const std::vector<Shunt>& extra, const char* topology) {
  try {
    return thevenin_at(s.network, bus, extra);
  } catch (const InputError& e) {
    throw InputError({s.file, 0, {}}, "", fmt::format("{} network: {}", topology, e.message()));
  }
}

}  // namespace

AnalysisResult analyze(const Scenario& s, const AnalyzeOptions& opt) {
  const GflConverterParams& conv = pick_converter(s, opt.converter);
  const FaultParams* fault = pick_fault(s, opt.fault);
  AnalysisResult result;
  json& out = result.report;
  json notes = json::array();
  if (s.converters.size() > 1)
    notes.push_back(
        "other converters are not represented in this single-converter analysis (open circuit)");

  const double k = converter_to_system(conv.s_mva, s.base);
  const Thevenin th_pre = thevenin_or_input_error(s, conv.bus, {}, "pre-fault");
  IdealConverter pre{th_pre, k, conv.refs, conv.lvrt};
  IdealConverter post =
      pre;  // no topology change at clearing: the post-fault network is the pre-fault one

  out["scenario"] = s.name;
  out["converter"] = conv.name;
  out["strategy"] = to_string(conv.lvrt.strategy);
  out["thevenin"]["pre_fault"] = thevenin_json(th_pre);
  out["thevenin"]["post_fault"] = thevenin_json(post.th);

  // Pre-fault operating point: θ_v = 0 with the reference currents (the highest-voltage root).
  const auto aligned = aligned_points(pre);
  if (aligned.empty())
    throw NumericalError(
        -1.0, fmt::format("converter '{}' at bus '{}'", conv.name, s.network.buses[conv.bus].name),
        "no pre-fault operating point: the reference current cannot be injected "
        "into this network (eqs. 2-3 have no solution)");
  const EquilibriumPoint& op = aligned.front();
  out["pre_fault"] = {{"u_pu", op.u_pu},
                      {"delta_deg", rad_to_deg(op.delta_rad)},
                      {"p_pu", op.p_pu},
                      {"q_pu", op.q_pu}};
  if (op.u_pu < conv.lvrt.u_low_pu)
    notes.push_back(
        fmt::format("the pre-fault voltage {:.4f} pu is below u_low_pu = {}: LVRT "
                    "would be active in steady state",
                    op.u_pu, conv.lvrt.u_low_pu));

  // Reference voltage of eqs. (6)/(7): the post-fault voltage at δ_c0 under the traditional law.
  IdealConverter post_trad = post;
  if (post_trad.lvrt.strategy == LvrtStrategy::kDecoupled)
    post_trad.lvrt.strategy = LvrtStrategy::kTraditional;
  double u_ref = op.u_pu;
  if (const auto pts = equilibria_at_delta(post_trad, op.delta_rad); !pts.empty())
    u_ref = nearest_by_voltage(pts, op.u_pu).u_pu;
  out["reference_voltage_pu"] = u_ref;
  json crit = json::array();
  for (double d : critical_angles(post_trad, u_ref)) crit.push_back(rad_to_deg(d));
  out["critical_delta_deg"] = crit;

  out["fault"] = nullptr;
  out["tendency"] = nullptr;
  if (fault) {
    const Thevenin th_on = thevenin_or_input_error(s, conv.bus, {fault->as_shunt()}, "on-fault");
    out["thevenin"]["on_fault"] = thevenin_json(th_on);
    IdealConverter on = pre;
    on.th = th_on;
    // During the fault the traditional law runs for both strategies (delayed activation).
    if (on.lvrt.strategy == LvrtStrategy::kDecoupled) {
      on.lvrt.strategy = LvrtStrategy::kTraditional;
      if (conv.lvrt.activation == DecoupledActivation::kTimer &&
          conv.lvrt.activation_delay_s < fault->duration_s)
        notes.push_back(fmt::format(
            "the decoupled law would activate {} s into a {} s fault; the on-fault trajectory "
            "here uses the traditional law throughout (eq. 11: the ideal decoupled law has no "
            "on-fault equilibrium in general)",
            conv.lvrt.activation_delay_s, fault->duration_s));
    }
    const double u_inception = std::abs(th_on.u_pu + th_on.z_pu * op.i_c_pu);
    const FaultClassification fc =
        classify_fault(on, op.delta_rad, fault->bus == conv.bus, fault->z_pu, u_inception);
    json f = {{"name", fault->name},
              {"bus", s.network.buses[fault->bus].name},
              {"class", to_string(fc.fault_class)},
              {"u_on_fault_pu", fc.u_on_fault_pu},
              {"threshold_pu", fc.threshold_pu},
              {"theta_v_on_fault_deg", rad_to_deg(fc.theta_v_rad)},
              {"u_cq_on_fault_pu", fc.u_cq_pu},
              {"delta_trend", to_string(fc.trend)},
              {"duration_s", fault->duration_s}};
    if (!fc.solvable) notes.push_back("no on-fault solution at the pre-fault PLL angle");

    // The ideal on-fault trajectory (eq. 13) gives the clearing angle.
    const IdealTrajectory tr =
        integrate_ideal(on, conv.pll, {op.delta_rad, 0.0}, fc.u_on_fault_pu, fault->duration_s);
    if (!tr.solvable) {
      notes.push_back("on-fault trajectory: " + tr.reason + " (loss of synchronism)");
      f["delta_at_clearing_deg"] = nullptr;
    } else {
      const double delta_clear = tr.delta_rad.back();
      f["delta_at_clearing_deg"] = rad_to_deg(delta_clear);
      f["delta_change_deg"] = rad_to_deg(delta_clear - op.delta_rad);
      if (const double slip = std::fabs(delta_clear - op.delta_rad); slip > kPi)
        notes.push_back(fmt::format(
            "the PLL turns {:.0f} deg during the fault (more than half a turn): the post-fault "
            "analysis below is at the wrapped clearing angle, and synchronism is doubtful",
            rad_to_deg(slip)));
      // At clearing the on-fault currents meet the post-fault network; the post-fault
      // equilibrium nearest that voltage is the start of the recovery.
      const EquilibriumPoint on_end =
          nearest_by_voltage(equilibria_at_delta(on, delta_clear), tr.u_pu.back());
      const double u_guess = std::abs(post.th.u_pu + post.th.z_pu * on_end.i_c_pu);
      const auto post_pts = equilibria_at_delta(post, delta_clear);
      if (post_pts.empty()) {
        notes.push_back("no post-fault equilibrium at the clearing angle");
      } else {
        const EquilibriumPoint& pc = nearest_by_voltage(post_pts, u_guess);
        f["post_at_clearing"] = point_json(pc);
        out["tendency"] = to_string(predict_tendency(fc, pc, u_ref, post));
        if (opt.phase_diagram) {
          const PhaseDiagram d = phase_diagram(post, op, pc, u_ref);
          result.phase_diagram = {
              {"scenario", s.name},
              {"u_g_th_pu", complex_json(d.u_g_th)},
              {"z_eq_pu", complex_json(d.z_eq)},
              {"pre_fault",
               {{"delta_deg", rad_to_deg(d.delta_c0_rad)},
                {"u_c_pu", complex_json(d.u_c0)},
                {"i_c_pu", complex_json(d.i_c0)},
                {"i_c_z_eq_pu", complex_json(d.i_c0_z)}}},
              {"post_fault",
               {{"delta_deg", rad_to_deg(d.delta_clear_rad)},
                {"u_c_pu", complex_json(d.u_c)},
                {"i_c_pu", complex_json(d.i_c)},
                {"i_c_z_eq_pu", complex_json(d.i_c_z)}}},
              {"reference_circle",
               {{"center_pu", complex_json(d.reference_circle.center)},
                {"radius_pu", d.reference_circle.radius}}},
              {"current_circle",
               {{"center_pu", complex_json(d.current_circle.center)},
                {"radius_pu", d.current_circle.radius}}},
              {"higher_voltage_directions_deg", range_json(d.higher_voltage_directions)},
              {"u_c_directions_deg", range_json(d.u_c_directions)},
              {"critical_delta_deg", crit}};
        }
      }
    }
    out["fault"] = f;
  }

  json eqs = json::array();
  for (double d : opt.delta_degs) {
    json sols = json::array();
    for (const auto& e : equilibria_at_delta(post, deg_to_rad(d))) sols.push_back(point_json(e));
    eqs.push_back({{"delta_deg", d}, {"solutions", sols}});
  }
  out["equilibria"] = eqs;
  out["notes"] = notes;

  if (opt.surface) {
    const SurfaceGrid& g = opt.grid;
    result.surface_header = {"u_pu",        "theta_v_deg", "p_actual_pu",
                             "q_actual_pu", "p_ideal_pu",  "q_ideal_pu"};
    for (int a = 0; a < g.u_points; ++a) {
      const double u = g.u_min_pu + (g.u_max_pu - g.u_min_pu) * a / std::max(1, g.u_points - 1);
      for (int b = 0; b < g.theta_points; ++b) {
        const double th = g.theta_min_deg +
                          (g.theta_max_deg - g.theta_min_deg) * b / std::max(1, g.theta_points - 1);
        const PowerInjection p = lvrt_power_injection(u, deg_to_rad(th), conv.lvrt, conv.refs);
        result.surface_rows.push_back(
            {u, th, k * p.p_actual, k * p.q_actual, k * p.p_ideal, k * p.q_ideal});
      }
    }
  }
  return result;
}

}  // namespace ibrsim
