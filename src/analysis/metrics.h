// The metrics of one simulation (SPEC.md §6), computed from the time series of any engine.
#pragma once

#include <limits>
#include <string>

#include <nlohmann/json.hpp>

#include "core/timeseries.h"

namespace ibrsim {

struct MetricContext {
  double fault_start_s = 0.0;
  double clearing_s = 0.0;
  double delta0_deg = 0.0;  // pre-fault PLL angle
  double recovery_low_pu = 0.9, recovery_high_pu = 1.1;
  // The u/p/q columns are meter readings over this window (the EMT engine's one-cycle
  // averages; 0 for instantaneous phasors). Such a meter still reads the fault until one window
  // after clearing, so the post-clearing extremes of U, P and Q start there.
  double meter_window_s = 0.0;
  // The post-clearing extremes of U, P, Q are the readings of a meter with this window (one
  // cycle in both engines' summaries: what an rms or PQ meter shows; a phasor's sub-cycle jump
  // at a switching is not a measurable peak). When the columns are instantaneous, the meter is
  // applied here (a trailing time average). 0: the samples themselves.
  double extremes_window_s = 0.0;
  // The post-clearing window ends just before this instant (the start of the next fault;
  // infinity: the end of the run).
  double post_end_s = std::numeric_limits<double>::infinity();
  // A fault is still applied at the end of the window: synchronism is "undetermined".
  bool faulted_at_end = false;
  // When the fault was fully interrupted, if later than clearing_s (the EMT engine's switches
  // open at their current zeros after the clearing command): the extremes start one meter
  // window after it. NaN: at clearing_s.
  double interrupted_s = std::numeric_limits<double>::quiet_NaN();
};

// Rows are in time order; two rows may share an instant (the states before and after an event).
// Reads the columns t_s and, prefixed by `prefix` (e.g. "gfl."), delta_deg, omega_rad_s, u_pu,
// p_mw, q_mvar (and u_dc_pu when present).
// Keys: max_voltage_pu_post, min_voltage_pu_post, max_q_mvar_post, min_q_mvar_post,
// min_p_mw_post, q_zero_time_s, delta_change_on_fault_deg, recovery_time_s, synchronism
// ("kept", "lost", or "undetermined" when a fault is still applied at the end of the window),
// max_udc_pu, settled; with the sequence channels u1_pu and u2_pu (an unbalanced fault)
// u1_on_fault_pu and u2_on_fault_pu, their values at the last sample before clearing; with
// i2_pu, max_i2_pu, the largest negative-sequence current before the window's end. A metric that
// does not occur (Q never falls to zero, no recovery, no clearing within the run) is null.
nlohmann::json compute_metrics(const TimeSeries& ts, const MetricContext& ctx,
                               const std::string& prefix = "");

}  // namespace ibrsim
