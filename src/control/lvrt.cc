#include "control/lvrt.h"

#include <algorithm>
#include <cmath>

#include "core/complex.h"

namespace ibrsim {

std::string to_string(LvrtStrategy s) {
  switch (s) {
    case LvrtStrategy::kNone:
      return "none";
    case LvrtStrategy::kTraditional:
      return "traditional";
    case LvrtStrategy::kDecoupled:
      return "decoupled";
  }
  return "?";
}

std::string to_string(DecoupledActivation a) {
  return a == DecoupledActivation::kTimer ? "timer" : "at_clearing";
}

std::string to_string(LvrtReference r) {
  return r == LvrtReference::kNominal ? "nominal" : "pre_fault";
}

LvrtParams lvrt_in_force(const LvrtParams& p, double u0_pu) {
  if (p.reference != LvrtReference::kPreFault) return p;
  LvrtParams q = p;
  q.u_low_pu += u0_pu - 1.0;
  q.reference = LvrtReference::kNominal;
  return q;
}

double lvrt_saturation_threshold_pu(const LvrtParams& p, const CurrentRefs& r) {
  return p.u_low_pu - r.i_max_pu / p.k_q;
}

DqCurrent lvrt_current(double u_pu, const LvrtParams& p, const CurrentRefs& r) {
  const double demand = std::max(0.0, p.k_q * (p.u_low_pu - u_pu));
  const double iq = -std::min(demand, r.i_max_pu);
  const double id =
      std::min(std::sqrt(std::max(0.0, r.i_max_pu * r.i_max_pu - iq * iq)), r.i_d_ref_pu);
  return {id, iq};
}

DqCurrent rotate_by_theta_v(DqCurrent primed, double theta_v_rad) {
  const double c = std::cos(theta_v_rad), s = std::sin(theta_v_rad);
  return {primed.d * c - primed.q * s, primed.q * c + primed.d * s};
}

DqCurrent converter_current(double u_pu, double theta_v_rad, LvrtMode mode, const LvrtParams& p,
                            const CurrentRefs& r) {
  DqCurrent primed = mode.lvrt_active && p.strategy != LvrtStrategy::kNone
                         ? lvrt_current(u_pu, p, r)
                         : DqCurrent{r.i_d_ref_pu, r.i_q_ref_pu};
  if (mode.decoupled_active) return rotate_by_theta_v(primed, theta_v_rad);
  return primed;
}

LvrtMode static_mode(double u_pu, const LvrtParams& p) {
  return {p.strategy != LvrtStrategy::kNone && u_pu < p.u_low_pu,
          p.strategy == LvrtStrategy::kDecoupled};
}

void enter_lvrt(LvrtLogic& logic, double t_s) {
  logic.mode.lvrt_active = true;
  logic.entered_at_s = t_s;
  logic.above_since_s = std::numeric_limits<double>::quiet_NaN();
  logic.in_band_since_s = std::numeric_limits<double>::quiet_NaN();
}

void voltage_recovered(LvrtLogic& logic, const LvrtParams& p, double t_s) {
  if (std::isnan(logic.above_since_s)) logic.above_since_s = t_s;
  if (t_s - logic.above_since_s >= p.exit_hold_s) exit_lvrt(logic);
}

void voltage_sagged_again(LvrtLogic& logic) {
  logic.above_since_s = std::numeric_limits<double>::quiet_NaN();
}

void exit_lvrt(LvrtLogic& logic) {
  logic.mode.lvrt_active = false;
  logic.above_since_s = std::numeric_limits<double>::quiet_NaN();
}

void activate_decoupled(LvrtLogic& logic, const LvrtParams& p) {
  if (p.strategy == LvrtStrategy::kDecoupled) logic.mode.decoupled_active = true;
  logic.in_band_since_s = std::numeric_limits<double>::quiet_NaN();
}

void release_decoupled(LvrtLogic& logic) {
  logic.mode.decoupled_active = false;
  logic.in_band_since_s = std::numeric_limits<double>::quiet_NaN();
}

void release_band_entered(LvrtLogic& logic, const LvrtParams& p, double t_s) {
  if (p.release_hold_s <= 0.0) {
    release_decoupled(logic);
    return;
  }
  if (std::isnan(logic.in_band_since_s)) logic.in_band_since_s = t_s;
  if (t_s - logic.in_band_since_s >= p.release_hold_s - kLvrtLevelMargin) release_decoupled(logic);
}

void release_band_left(LvrtLogic& logic) {
  logic.in_band_since_s = std::numeric_limits<double>::quiet_NaN();
}

double decoupled_due_s(const LvrtLogic& logic, const LvrtParams& p) {
  return logic.entered_at_s + p.activation_delay_s;
}

void settle_lvrt_logic(LvrtLogic& logic, const LvrtParams& p, double t_s, double u_pu,
                       double theta_v_rad) {
  if (p.strategy == LvrtStrategy::kNone) {
    logic.mode = {};
    return;
  }
  constexpr double eps = kLvrtLevelMargin;
  LvrtMode& m = logic.mode;
  if (!m.lvrt_active && u_pu < p.u_low_pu - eps) {
    enter_lvrt(logic, t_s);
  } else if (m.lvrt_active) {
    if (u_pu > lvrt_exit_level_pu(p) + eps) {
      if (std::isnan(logic.above_since_s)) logic.above_since_s = t_s;
      if (t_s - logic.above_since_s >= p.exit_hold_s - eps) exit_lvrt(logic);
    } else if (u_pu < lvrt_exit_level_pu(p) - eps) {
      voltage_sagged_again(logic);
    }
  }
  if (p.strategy != LvrtStrategy::kDecoupled) {
    m.decoupled_active = false;
    return;
  }
  if (!m.decoupled_active) {
    if (p.activation == DecoupledActivation::kTimer && m.lvrt_active &&
        t_s >= decoupled_due_s(logic, p) - eps)
      activate_decoupled(logic, p);
  } else if (!m.lvrt_active) {
    // The band's edges are the guards' business; the level check acts only clearly inside or
    // outside it (1 % of the band), because at an instant a guard was just located an
    // algebraic θ_v (no measurement filter) moves by the re-solve's tolerance, which would
    // otherwise restart or stop the hold timer it had just set.
    const double thr = deg_to_rad(p.release_theta_deg), margin = std::max(eps, 0.01 * thr);
    if (std::fabs(theta_v_rad) < thr - margin)
      release_band_entered(logic, p, t_s);
    else if (std::fabs(theta_v_rad) > thr + margin)
      release_band_left(logic);
  }
}

bool lvrt_fault_cleared(LvrtLogic& logic, const LvrtParams& p) {
  if (p.strategy != LvrtStrategy::kDecoupled || p.activation != DecoupledActivation::kAtClearing ||
      logic.clearing_seen)
    return false;
  logic.clearing_seen = true;
  if (!logic.mode.lvrt_active || logic.mode.decoupled_active) return false;
  activate_decoupled(logic, p);
  return true;
}

}  // namespace ibrsim
