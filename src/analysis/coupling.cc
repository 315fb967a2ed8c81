#include "analysis/coupling.h"

#include <algorithm>
#include <cmath>

namespace ibrsim {

std::string to_string(FaultClass c) {
  switch (c) {
    case FaultClass::kPcc:
      return "pcc";
    case FaultClass::kNearby:
      return "nearby";
    case FaultClass::kRemote:
      return "remote";
  }
  return "?";
}

std::string to_string(DeltaTrend t) {
  switch (t) {
    case DeltaTrend::kIncrease:
      return "increase";
    case DeltaTrend::kDecrease:
      return "decrease";
    case DeltaTrend::kNegligible:
      return "negligible";
  }
  return "?";
}

std::string to_string(Tendency t) {
  switch (t) {
    case Tendency::kHighVoltage:
      return "high_voltage";
    case Tendency::kLowVoltage:
      return "low_voltage";
    case Tendency::kLowVoltageAndDcOvervoltage:
      return "low_voltage_and_dc_overvoltage";
    case Tendency::kNegligible:
      return "negligible";
  }
  return "?";
}

PowerInjection power_injection(double u, double theta_v, DqCurrent i) {
  const double c = std::cos(theta_v), s = std::sin(theta_v);
  return {i.d * u * c + i.q * u * s, i.d * u * s - i.q * u * c, i.d * u, -i.q * u};
}

PowerInjection lvrt_power_injection(double u, double theta_v, const LvrtParams& p,
                                    const CurrentRefs& r) {
  const DqCurrent i = u < p.u_low_pu && p.strategy != LvrtStrategy::kNone
                          ? lvrt_current(u, p, r)
                          : DqCurrent{r.i_d_ref_pu, r.i_q_ref_pu};
  return power_injection(u, theta_v, i);
}

FaultClassification classify_fault(const IdealConverter& on_fault, double delta_c0,
                                   bool fault_at_converter_bus, Complex z_fault,
                                   double u_at_inception, const ClassificationOptions& opt) {
  IdealConverter trad = on_fault;
  trad.lvrt.strategy = LvrtStrategy::kTraditional;
  FaultClassification fc;
  fc.threshold_pu = lvrt_saturation_threshold_pu(trad.lvrt, trad.refs);
  const auto pts = equilibria_at_delta(trad, delta_c0);
  if (pts.empty()) {
    fc.solvable = false;
  } else {
    const EquilibriumPoint& e = nearest_by_voltage(pts, u_at_inception);
    fc.u_on_fault_pu = e.u_pu;
    fc.theta_v_rad = e.theta_v_rad;
    fc.u_cq_pu = e.u_pu * std::sin(e.theta_v_rad);
  }
  if (fault_at_converter_bus && std::abs(z_fault) <= opt.pcc_fault_z_pu)
    fc.fault_class = FaultClass::kPcc;
  else if (fc.u_on_fault_pu < fc.threshold_pu)
    fc.fault_class = FaultClass::kNearby;
  else
    fc.fault_class = FaultClass::kRemote;
  if (std::fabs(fc.u_cq_pu) < opt.trend_u_cq_pu)
    fc.trend = DeltaTrend::kNegligible;
  else
    fc.trend = fc.u_cq_pu > 0.0 ? DeltaTrend::kIncrease : DeltaTrend::kDecrease;
  return fc;
}

std::vector<double> critical_angles(const IdealConverter& post_fault, double u_ref) {
  IdealConverter trad = post_fault;
  trad.lvrt.strategy = post_fault.lvrt.strategy == LvrtStrategy::kNone ? LvrtStrategy::kNone
                                                                       : LvrtStrategy::kTraditional;
  const DqCurrent i = primed_current(trad, u_ref);
  const Complex w = trad.th.z_pu * trad.k * Complex(i.d, i.q);
  const double a = std::abs(trad.th.u_pu), r = std::abs(w);
  if (a == 0.0 || r == 0.0) return {};
  const double c = (u_ref * u_ref - a * a - r * r) / (2.0 * a * r);
  if (c < -1.0 || c > 1.0) return {};
  const double x = std::acos(c), base = std::arg(trad.th.u_pu) - std::arg(w);
  std::vector<double> out{wrap_pi(base + x)};
  if (x > 1e-12 && x < kPi - 1e-12) out.push_back(wrap_pi(base - x));
  std::sort(out.begin(), out.end());
  return out;
}

Tendency predict_tendency(const FaultClassification& fc, const EquilibriumPoint& post, double u_ref,
                          const IdealConverter& post_fault, const TendencyOptions& opt) {
  if (fc.fault_class == FaultClass::kPcc || fc.trend == DeltaTrend::kNegligible)
    return Tendency::kNegligible;
  const double du = post.u_pu - u_ref;
  if (std::fabs(du) < opt.voltage_tol_pu) return Tendency::kNegligible;
  if (du > 0.0) return Tendency::kHighVoltage;
  // Ideal active power of eq. (4) for the primed current at this voltage, system base.
  const double p_ideal = primed_current(post_fault, post.u_pu).d * post.u_pu * post_fault.k;
  const double margin =
      std::max(opt.power_tol_pu, opt.power_shortfall_fraction * std::fabs(p_ideal));
  return post.p_pu < p_ideal - margin ? Tendency::kLowVoltageAndDcOvervoltage
                                      : Tendency::kLowVoltage;
}

namespace {
// Directions ψ of a radius-r vector from `center` for which |center + r·e^{jψ}| > u_ref.
AngleRange outside_directions(Complex center, double r, double u_ref) {
  AngleRange out;
  const double a = std::abs(center);
  if (r == 0.0 || a == 0.0) {
    out.full = a + r > u_ref;
    out.empty = !out.full;
    return out;
  }
  const double c = (u_ref * u_ref - a * a - r * r) / (2.0 * a * r);
  if (c < -1.0) {
    out.full = true;
  } else if (c >= 1.0) {
    out.empty = true;
  } else {
    const double x = std::acos(c);
    out.from_rad = wrap_pi(std::arg(center) - x);
    out.to_rad = wrap_pi(std::arg(center) + x);
  }
  return out;
}
}  // namespace

PhaseDiagram phase_diagram(const IdealConverter& post_fault, const EquilibriumPoint& pre,
                           const EquilibriumPoint& post, double u_ref) {
  PhaseDiagram d;
  d.u_g_th = post_fault.th.u_pu;
  d.z_eq = post_fault.th.z_pu;
  d.u_c0 = pre.u_c;
  d.i_c0 = pre.i_c_pu;
  d.i_c0_z = pre.i_c_pu * post_fault.th.z_pu;
  d.delta_c0_rad = pre.delta_rad;
  d.u_c = post.u_c;
  d.i_c = post.i_c_pu;
  d.i_c_z = post.i_c_pu * post_fault.th.z_pu;
  d.delta_clear_rad = post.delta_rad;
  d.reference_circle = {0.0, u_ref};
  const double r = std::abs(d.i_c_z);
  d.current_circle = {d.u_g_th, r};
  d.higher_voltage_directions = outside_directions(d.u_g_th, r, u_ref);
  const double a = std::abs(d.u_g_th);
  if (r >= a) {
    d.u_c_directions.full = true;
  } else {
    const double half = std::asin(r / a);
    d.u_c_directions.from_rad = wrap_pi(std::arg(d.u_g_th) - half);
    d.u_c_directions.to_rad = wrap_pi(std::arg(d.u_g_th) + half);
  }
  return d;
}

}  // namespace ibrsim
