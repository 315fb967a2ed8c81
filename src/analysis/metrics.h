// The metrics of one simulation (SPEC.md §6), computed from the time series of any engine.
#pragma once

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
};

// Rows are in time order; two rows may share an instant (the states before and after an event).
// Reads the columns t_s, delta_deg, omega_rad_s, u_pu, p_mw, q_mvar (and u_dc_pu when present).
// Keys: max_voltage_pu_post, min_voltage_pu_post, max_q_mvar_post, min_q_mvar_post,
// min_p_mw_post, q_zero_time_s, delta_change_on_fault_deg, recovery_time_s, synchronism,
// max_udc_pu, settled. A metric that does not occur (Q never falls to zero, no recovery) is null.
nlohmann::json compute_metrics(const TimeSeries& ts, const MetricContext& ctx);

}  // namespace ibrsim
