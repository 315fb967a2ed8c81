#include "studies/analyze.h"

#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "analysis/coupling.h"
#include "core/error.h"
#include "core/text.h"
#include "devices/gfl_converter/ideal_converter.h"
#include "network/thevenin.h"
#include "rms/rms_engine.h"
#include "sim/device_set.h"
#include "sim/ports.h"
#include "sim/power_flow_init.h"
#include "sim/steady_state.h"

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

const FaultParams* pick_fault(const Scenario& s, const std::string& name) {
  if (name.empty()) return s.faults.empty() ? nullptr : &s.faults.front();
  if (const auto* f = s.find_fault(name)) return f;
  std::vector<std::string> names;
  for (const auto& f : s.faults) names.push_back(f.name);
  throw InputError({}, "--fault",
                   fmt::format("no fault named \"{}\"; the scenario has: {}", name,
                               names.empty() ? "(none)" : join(names)));
}

Thevenin thevenin_or_input_error(const Scenario& s, const Network& net, std::size_t bus,
                                 const std::vector<Shunt>& extra, const char* topology) {
  try {
    return thevenin_at(net, bus, extra);
  } catch (const InputError& e) {
    throw InputError({s.file, 0, {}}, "", fmt::format("{} network: {}", topology, e.message()));
  }
}

// The network as the static analysis sees it: every motor as its equivalent-circuit impedance
// at the given slip (system base).
Network with_motors(const Scenario& s, Network net, const std::vector<double>& slips) {
  for (std::size_t m = 0; m < s.motors.size(); ++m)
    net.shunts.push_back(
        {"motor " + s.motors[m].name, s.motors[m].bus,
         1.0 / motor_admittance_system_pu(s.motors[m], slips[m], s.base.s_base_mva)});
  return net;
}

// The state at the clearing instant of an ideal converter (dynamics zero, traditional law) with
// the motors' slip dynamics: the RMS engine run up to clearing.
struct ClearingState {
  double delta_rad = 0.0;
  std::vector<double> slips;
};
ClearingState clearing_by_rms(const Scenario& s, const GflConverterParams& conv,
                              const FaultParams& fault) {
  Scenario ideal = s;
  for (auto& c : ideal.converters) {
    c.dynamics = {};
    if (c.lvrt.strategy == LvrtStrategy::kDecoupled) c.lvrt.strategy = LvrtStrategy::kTraditional;
  }
  ideal.faults = {fault};
  ideal.simulation.t_end_s = fault.clearing_s();
  ideal.simulation.output_step_s =
      std::max(std::min(ideal.simulation.output_step_s, fault.duration_s / 10.0), 1e-6);
  ideal.simulation.max_step_s =
      std::min(ideal.simulation.max_step_s, ideal.simulation.output_step_s);
  RmsOptions o;
  o.converter = conv.name;
  const SimulationResult r = simulate_rms(ideal, o);
  const auto& last = r.series.rows.back();
  ClearingState cs;
  cs.delta_rad = deg_to_rad(last[r.series.col("delta_deg")]);
  for (const auto& m : s.motors)
    cs.slips.push_back(last[r.series.col("motor_" + m.name + "_slip")]);
  return cs;
}

}  // namespace

AnalysisResult analyze(const Scenario& scenario, const AnalyzeOptions& opt) {
  std::optional<Scenario> initialized;
  const Scenario& s = dynamic_scenario(scenario, initialized, "analyze");
  // PLL angles a user asked for: finite and within a few turns (one period is 360°).
  auto check_angle = [&](double d, const char* dashed) {
    if (!(std::fabs(d) <= 3600.0))
      throw InputError({}, option_name(opt.naming, dashed),
                       fmt::format("expected a PLL angle between -3600 and 3600 deg, got {}", d));
  };
  for (double d : opt.delta_degs) check_angle(d, "delta-deg");
  if (opt.phase_delta_deg) check_angle(*opt.phase_delta_deg, "phase-delta-deg");
  const SurfaceGrid& sg = opt.grid;
  if (!(sg.u_points >= 2 && sg.u_points <= 10001 && sg.theta_points >= 2 &&
        sg.theta_points <= 10001 && std::isfinite(sg.u_min_pu) && std::isfinite(sg.u_max_pu) &&
        sg.u_min_pu >= 0.0 && sg.u_max_pu > sg.u_min_pu && std::isfinite(sg.theta_min_deg) &&
        std::isfinite(sg.theta_max_deg) && sg.theta_max_deg > sg.theta_min_deg))
    throw InputError({}, option_name(opt.naming, "surface"),
                     "expected a surface grid of 2 to 10001 points per axis over finite, "
                     "increasing ranges with u >= 0");
  const GflConverterParams& conv = s.select_converter(opt.converter);
  const FaultParams* fault = pick_fault(s, opt.fault);
  AnalysisResult result;
  json& out = result.report;
  json notes = json::array();
  if (s.converters.size() > 1)
    notes.push_back(
        "other converters are not represented in this single-converter analysis (open circuit)");

  const double k = converter_to_system(conv.s_mva, s.base);
  // Motors enter the static analysis as impedances at their slip: the pre-fault slip from the
  // steady state, the post-fault slip from the on-fault dynamics (eq. 7).
  // Synchronous machines enter as sources: E′ behind r_a + j·x′_d at their operating point
  // (SyncMachine::transient_source), the usual first-swing view.
  std::vector<double> slip0;
  Network base_net = s.network;
  // The devices in the negative and zero sequences (an unbalanced fault): open unless a motor
  // or a machine is there (at its operating point).
  DeviceSequenceShunts seq;
  seq.y2.assign(s.network.buses.size(), 0.0);
  seq.y0.assign(s.network.buses.size(), 0.0);
  if (!s.motors.empty() || !s.machines.empty()) {
    DeviceSet devices = make_devices(s);
    PortNetwork ports(s, devices.buses());
    solve_steady_state(devices, ports);
    seq = device_sequence_shunts(devices, s.network.buses.size());
    for (const InductionMotor* m : devices.motors) slip0.push_back(m->slip0());
    add_machines_as_sources(devices, base_net);
    if (!s.machines.empty())
      notes.push_back(
          "synchronous machines are sources E' behind r_a + jx'_d at their operating point "
          "(saliency neglected)");
  }
  const Network net_pre = with_motors(s, base_net, slip0);
  const Thevenin th_pre = thevenin_or_input_error(s, net_pre, conv.bus, {}, "pre-fault");
  IdealConverter pre{th_pre, k, conv.refs, conv.lvrt};
  // The post-fault network is the pre-fault one, motors aside, unless the fault trips branches.
  IdealConverter post = pre;
  if (fault && !fault->trip_branches.empty()) {
    post.th = thevenin_or_input_error(
        s, with_motors(s, without_branches(base_net, fault->trip_branches), slip0), conv.bus, {},
        "post-fault");
    notes.push_back("the fault trips " + tripped_branches_text(s, *fault) +
                    ": the post-fault network is without them");
  }

  out["scenario"] = s.name;
  out["converter"] = conv.name;
  out["strategy"] = to_string(conv.lvrt.strategy);
  out["thevenin"]["pre_fault"] = thevenin_json(th_pre);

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
  if (!slip0.empty()) {
    json sl = json::object();
    for (std::size_t m = 0; m < s.motors.size(); ++m) sl[s.motors[m].name] = slip0[m];
    out["pre_fault"]["motor_slip"] = sl;
  }
  // The LVRT levels in force: measured against this voltage when the dip is relative to it.
  pre.lvrt = post.lvrt = lvrt_in_force(conv.lvrt, op.u_pu);
  out["u_low_in_force_pu"] = pre.lvrt.u_low_pu;
  if (conv.lvrt.reference == LvrtReference::kPreFault)
    notes.push_back(fmt::format(
        "the LVRT dip is measured against the pre-fault voltage {:.4f} pu: U_low in force {:.4f} "
        "pu",
        op.u_pu, pre.lvrt.u_low_pu));
  else if (op.u_pu < conv.lvrt.u_low_pu)
    notes.push_back(
        fmt::format("the pre-fault voltage {:.4f} pu is below u_low_pu = {}: LVRT "
                    "would be active in steady state",
                    op.u_pu, conv.lvrt.u_low_pu));

  out["fault"] = nullptr;
  out["tendency"] = nullptr;
  std::optional<FaultClassification> fc;
  std::optional<EquilibriumPoint> post_at_clearing;
  if (fault) {
    // The fault as the positive sequence sees it (item 7 of issue #26): a three-phase fault its
    // shunt z; an unbalanced one Z_f1 from the sequence networks at its bus (SPEC.md §2b).
    std::vector<Shunt> on_shunts = {fault->as_shunt()};
    Complex z_class = fault->z_pu;
    json sequence = nullptr;
    if (fault->open_conductor())
      throw InputError(fault->type_where, "fault." + fault->name + ".type",
                       fmt::format("analyze classifies shunt faults (Section III): fault '{}' is "
                                   "an open conductor (type = \"{}\"), a series unbalance; "
                                   "simulate it (either engine)",
                                   fault->name, fault->type_name()));
    if (!fault->balanced()) {
      std::vector<bool> active(s.faults.size(), false);
      active[static_cast<std::size_t>(fault - s.faults.data())] = true;
      const FaultedTopology t = faulted_topology(s, active, {}, &seq);
      on_shunts = t.extra;
      const FaultSequenceEquivalent& eq = *t.unbalanced;
      const auto finite_json = [](Complex z) {
        return std::isfinite(std::abs(z)) ? complex_json(z) : json(nullptr);
      };
      z_class = eq.z_f1 ? *eq.z_f1 : Complex(std::numeric_limits<double>::infinity(), 0.0);
      sequence = {{"type", fault->type_name()},
                  {"z2_pu", finite_json(eq.z2())},
                  {"z0_pu", fault->grounded() ? finite_json(eq.z0()) : json(nullptr)},
                  {"z_f1_pu", eq.z_f1 ? complex_json(*eq.z_f1) : json(nullptr)}};
      notes.push_back(fmt::format(
          "fault {} is a {} fault: classified for the positive sequence with its shunt Z_f1 "
          "{} from the sequence networks at bus '{}' (SPEC.md §2b; motors at slip 2 - s0, "
          "machines behind x2); exact while the converters inject balanced currents, a "
          "first-order view when a converter injects negative-sequence current",
          fault->name, fault_type_words(fault->type),
          eq.z_f1 ? fmt::format("= {:.4f}{:+.4f}j pu", eq.z_f1->real(), eq.z_f1->imag())
                  : std::string("infinite (no zero-sequence path: no fault current)"),
          s.network.buses[fault->bus].name));
    }
    const Thevenin th_on = thevenin_or_input_error(s, net_pre, conv.bus, on_shunts, "on-fault");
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
    fc = classify_fault(on, op.delta_rad, fault->bus == conv.bus, z_class, u_inception);
    json f = {{"name", fault->name},
              {"bus", s.network.buses[fault->bus].name},
              {"class", to_string(fc->fault_class)},
              {"u_on_fault_pu", fc->u_on_fault_pu},
              {"threshold_pu", fc->threshold_pu},
              {"theta_v_on_fault_deg", rad_to_deg(fc->theta_v_rad)},
              {"u_cq_on_fault_pu", fc->u_cq_pu},
              {"delta_trend", to_string(fc->trend)},
              {"duration_s", fault->duration_s},
              {"delta_at_clearing_deg", nullptr}};
    if (!sequence.is_null()) f["sequence"] = sequence;
    if (!fc->solvable) notes.push_back("no on-fault solution at the pre-fault PLL angle");

    // The clearing angle: the ideal on-fault trajectory (eq. 13); with motors, the RMS engine
    // with an ideal converter, which also gives the slip at clearing.
    std::optional<double> delta_clear;
    IdealConverter on_end = on;
    if (s.motors.empty()) {
      const IdealTrajectory tr =
          integrate_ideal(on, conv.pll, {op.delta_rad, 0.0}, fc->u_on_fault_pu, fault->duration_s);
      if (tr.solvable)
        delta_clear = tr.delta_rad.back();
      else
        notes.push_back("on-fault trajectory: " + tr.reason + " (loss of synchronism)");
    } else {
      try {
        const ClearingState cs = clearing_by_rms(s, conv, *fault);
        delta_clear = cs.delta_rad;
        post.th = thevenin_or_input_error(
            s, with_motors(s, without_branches(base_net, fault->trip_branches), cs.slips), conv.bus,
            {}, "post-fault");
        on_end.th = thevenin_or_input_error(s, with_motors(s, base_net, cs.slips), conv.bus,
                                            on_shunts, "on-fault");
        json sl = json::object();
        for (std::size_t m = 0; m < s.motors.size(); ++m) sl[s.motors[m].name] = cs.slips[m];
        f["motor_slip_at_clearing"] = sl;
      } catch (const NumericalError& e) {
        notes.push_back(std::string("on-fault trajectory (RMS, ideal converter): ") + e.what());
      }
    }
    if (delta_clear) {
      f["delta_at_clearing_deg"] = rad_to_deg(*delta_clear);
      f["delta_change_deg"] = rad_to_deg(*delta_clear - op.delta_rad);
      if (const double turn = std::fabs(*delta_clear - op.delta_rad); turn > kPi)
        notes.push_back(fmt::format(
            "the PLL turns {:.0f} deg during the fault (more than half a turn): the post-fault "
            "analysis below is at the wrapped clearing angle, and synchronism is doubtful",
            rad_to_deg(turn)));
      // At clearing the on-fault currents meet the post-fault network; the post-fault
      // equilibrium nearest that voltage is the start of the recovery.
      const auto on_pts = equilibria_at_delta(on_end, *delta_clear);
      const double u_on_end =
          on_pts.empty() ? fc->u_on_fault_pu : nearest_by_voltage(on_pts, fc->u_on_fault_pu).u_pu;
      const Complex i_on_end =
          on_pts.empty() ? op.i_c_pu : nearest_by_voltage(on_pts, u_on_end).i_c_pu;
      const double u_guess = std::abs(post.th.u_pu + post.th.z_pu * i_on_end);
      const auto post_pts = equilibria_at_delta(post, *delta_clear);
      if (post_pts.empty()) {
        notes.push_back("no post-fault equilibrium at the clearing angle");
      } else {
        post_at_clearing = nearest_by_voltage(post_pts, u_guess);
        f["post_at_clearing"] = point_json(*post_at_clearing);
      }
    }
    out["fault"] = f;
  }
  out["thevenin"]["post_fault"] = thevenin_json(post.th);

  // Reference voltage of eqs. (6)/(7): the post-fault voltage at δ_c0 under the traditional law
  // (U_c0 itself when the network is unchanged; U'_c0 with motors).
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

  if (fc && post_at_clearing) {
    out["tendency"] = to_string(predict_tendency(*fc, *post_at_clearing, u_ref, post));
    if (opt.phase_diagram) {
      EquilibriumPoint at = *post_at_clearing;
      if (opt.phase_delta_deg) {
        const auto p = track_equilibrium(post, deg_to_rad(*opt.phase_delta_deg), at.u_pu);
        if (!p)
          throw InputError(
              {}, "--phase-delta-deg",
              fmt::format("no post-fault equilibrium at delta_c = {} deg", *opt.phase_delta_deg));
        at = *p;
      }
      const PhaseDiagram d = phase_diagram(post, op, at, u_ref);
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
        const PowerInjection p = lvrt_power_injection(u, deg_to_rad(th), pre.lvrt, conv.refs);
        result.surface_rows.push_back(
            {u, th, k * p.p_actual, k * p.q_actual, k * p.p_ideal, k * p.q_ideal});
      }
    }
  }
  return result;
}

}  // namespace ibrsim
