// LVRT current laws (SPEC.md §3), written once and used by every engine and by the analysis.
// Currents are on the converter's own base; voltages in pu.
#pragma once

#include <cmath>
#include <limits>
#include <optional>
#include <string>

#include "control/negative_sequence.h"

namespace ibrsim {

enum class LvrtStrategy { kNone, kTraditional, kDecoupled };
enum class DecoupledActivation { kTimer, kAtClearing };
// What the voltage dip is measured against. kNominal: U itself (U_low in pu of nominal, the
// paper's). kPreFault: the deviation from the pre-fault steady voltage U_0, as grid codes define
// dynamic voltage support (VDE-AR-N 4120/4130 §10.2.3; ENTSO-E RfG Art. 20: the deviation from
// a one-minute mean, a deadband around it): the levels and the law shift by U_0 − 1, so that the
// deadband is 1 − U_low below U_0 and a converter is never in LVRT in its own steady state.
enum class LvrtReference { kNominal, kPreFault };

std::string to_string(LvrtStrategy s);
std::string to_string(DecoupledActivation a);
std::string to_string(LvrtReference r);

struct LvrtParams {
  LvrtStrategy strategy = LvrtStrategy::kTraditional;
  double u_low_pu = 0.9;            // U_low: LVRT active while measured U < U_low
  double k_q = 1.5;                 // K_q: reactive current gain, converter pu / pu
  double activation_delay_s = 0.1;  // t_act of Fig. 11 (decoupled only)
  DecoupledActivation activation = DecoupledActivation::kTimer;
  double exit_hysteresis_pu = 0.0;  // LVRT exits when U >= U_low + hysteresis
  double exit_hold_s = 0.0;         // ... and has stayed there this long
  double release_theta_deg = 1.0;   // decoupled compensation released once |θ_v| < this
  double release_hold_s = 0.02;     // ... and has stayed there this long (0: at the crossing)
  LvrtReference reference = LvrtReference::kNominal;
  // The negative-sequence current under unbalance and the phase-current limit
  // (control/negative_sequence.h); law kNone by default: balanced currents.
  NegativeSequenceParams negative_sequence;
};

// The parameters in force for a converter whose pre-fault steady voltage is u0: with
// reference = kPreFault, U_low shifted by u0 − 1 (and the reference then resolved to kNominal);
// otherwise p itself.
LvrtParams lvrt_in_force(const LvrtParams& p, double u0_pu);

struct CurrentRefs {
  double i_max_pu = 1.0;    // I_max
  double i_d_ref_pu = 0.0;  // I_cd,ref
  double i_q_ref_pu = 0.0;  // I_cq,ref
};

struct DqCurrent {
  double d = 0.0;
  double q = 0.0;
};

// U_low − I_max/K_q: below it I_cq saturates at −I_max (eq. 2; eq. 9 corrected, SPEC.md §7).
double lvrt_saturation_threshold_pu(const LvrtParams& p, const CurrentRefs& r);

// Eq. (2) corrected (SPEC.md §7), the law while LVRT is active:
//   I_cq = −min(K_q·(U_low − U), I_max),  I_cd = min(√(I_max² − I_cq²), I_cd,ref).
// K_q·(U_low − U) is clamped at 0 from below (U above U_low inside an exit hysteresis band).
DqCurrent lvrt_current(double u_pu, const LvrtParams& p, const CurrentRefs& r);

// Eq. (8): I_cd + jI_cq = (I'_cd + jI'_cq)·e^{jθ_v}, so that P_c = I'_cd·U_c and
// Q_c = I'_cq·U_c (eq. 10).
DqCurrent rotate_by_theta_v(DqCurrent primed, double theta_v_rad);

// The discrete part of the LVRT logic: which law is in force.
struct LvrtMode {
  bool lvrt_active = false;       // Switch 2 of Fig. 11 in position B
  bool decoupled_active = false;  // Switch 1 in the decoupled position (compensation applied)
};

// The current command of the converter for a measured magnitude U and PLL error θ_v:
// I' = lvrt_current(U) when LVRT is active, else the references; rotated by θ_v when the
// decoupled compensation is in force.
DqCurrent converter_current(double u_pu, double theta_v_rad, LvrtMode mode, const LvrtParams& p,
                            const CurrentRefs& r);

// The mode a static analysis uses for an equilibrium at voltage U: LVRT active below U_low,
// the decoupled compensation in force whenever the strategy is decoupled (it is the identity
// at θ_v = 0).
LvrtMode static_mode(double u_pu, const LvrtParams& p);

// State of the switching logic of Fig. 11. The devices advance it: at the instants their guards
// locate (enter_lvrt, voltage_recovered, ... below) and, after a jump, by the level check
// settle_lvrt_logic.
struct LvrtLogic {
  LvrtMode mode;
  double entered_at_s = -std::numeric_limits<double>::infinity();
  double above_since_s = std::numeric_limits<double>::quiet_NaN();    // exit-hold timer start
  double in_band_since_s = std::numeric_limits<double>::quiet_NaN();  // release-hold timer start
  bool clearing_seen = false;  // activation = "at_clearing" fires once, at the first clearing
};

// The transitions of the logic.
void enter_lvrt(LvrtLogic& logic, double t_s);
// U has risen to the exit level: starts the hold timer, or exits at once when exit_hold_s = 0.
void voltage_recovered(LvrtLogic& logic, const LvrtParams& p, double t_s);
// U has dropped back below the exit level before the hold timer expired.
void voltage_sagged_again(LvrtLogic& logic);
void exit_lvrt(LvrtLogic& logic);
void activate_decoupled(LvrtLogic& logic, const LvrtParams& p);
void release_decoupled(LvrtLogic& logic);
// |θ_v| has come inside the release band (LVRT off, compensation in force): releases at once
// when release_hold_s = 0, else starts the release-hold timer.
void release_band_entered(LvrtLogic& logic, const LvrtParams& p, double t_s);
// |θ_v| has left the band before the release hold expired: the timer stops.
void release_band_left(LvrtLogic& logic);
// The voltage at which an active LVRT starts to exit.
inline double lvrt_exit_level_pu(const LvrtParams& p) {
  return p.u_low_pu + p.exit_hysteresis_pu;
}
// When the decoupled compensation is due under activation = "timer" (entry + t_act).
double decoupled_due_s(const LvrtLogic& logic, const LvrtParams& p);
// A hold is running: U is above the exit level, LVRT still active.
inline bool exit_hold_running(const LvrtLogic& logic) {
  return logic.mode.lvrt_active && !std::isnan(logic.above_since_s);
}

// The compensation is in force with LVRT off: the release is armed.
inline bool release_armed(const LvrtLogic& logic) {
  return logic.mode.decoupled_active && !logic.mode.lvrt_active;
}
// A release hold is running: |θ_v| is inside the band, the compensation still in force.
inline bool release_hold_running(const LvrtLogic& logic) {
  return release_armed(logic) && !std::isnan(logic.in_band_since_s);
}

// Levels are compared with this margin (pu, rad) and timers count from this long (s) before
// their instant, so that the level check at an instant a guard was just located at neither
// re-crosses that threshold nor misses a timer that is due exactly then.
inline constexpr double kLvrtLevelMargin = 1e-9;

// The level check of the logic: applies every transition valid at time t for measured U and
// θ_v (entry below U_low, exit or hold at the exit level, the activation timer, the release
// below the θ_v threshold), in that order, as a fixed-step engine polling it would.
void settle_lvrt_logic(LvrtLogic& logic, const LvrtParams& p, double t_s, double u_pu,
                       double theta_v_rad);

// A fault has cleared: under activation = "at_clearing" the first clearing switches the
// decoupled compensation on, if LVRT is active then (before the voltage jump can end LVRT).
// Returns whether it switched.
bool lvrt_fault_cleared(LvrtLogic& logic, const LvrtParams& p);

}  // namespace ibrsim
