#include "analysis/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ibrsim {

namespace {
// Linear interpolation of column `c` at time t.
double at_time(const TimeSeries& ts, std::size_t tc, std::size_t c, double t) {
  const auto& rows = ts.rows;
  if (rows.empty()) return std::numeric_limits<double>::quiet_NaN();
  if (t <= rows.front()[tc]) return rows.front()[c];
  for (std::size_t i = 1; i < rows.size(); ++i)
    if (rows[i][tc] >= t) {
      const double t0 = rows[i - 1][tc], t1 = rows[i][tc];
      const double a = t1 > t0 ? (t - t0) / (t1 - t0) : 1.0;
      return rows[i - 1][c] + a * (rows[i][c] - rows[i - 1][c]);
    }
  return rows.back()[c];
}
}  // namespace

nlohmann::json compute_metrics(const TimeSeries& ts, const MetricContext& ctx) {
  using nlohmann::json;
  const std::size_t t = ts.col("t_s"), u = ts.col("u_pu"), p = ts.col("p_mw"), q = ts.col("q_mvar"),
                    d = ts.col("delta_deg"), w = ts.col("omega_rad_s");
  const double inf = std::numeric_limits<double>::infinity();
  double umax = -inf, umin = inf, qmax = -inf, qmin = inf, pmin = inf;
  json q_zero = nullptr;
  double last_outside = ctx.clearing_s;
  bool any_post = false, outside_at_end = false;
  const std::vector<double>* prev = nullptr;
  for (std::size_t i = 0; i < ts.rows.size(); ++i) {
    const auto& r = ts.rows[i];
    // "Post" starts after clearing. Of two rows at the clearing instant (before and after the
    // event), the second holds the post-clearing state.
    const bool second_at_clearing = r[t] == ctx.clearing_s && i > 0 && ts.rows[i - 1][t] == r[t];
    if (r[t] < ctx.clearing_s || (r[t] == ctx.clearing_s && !second_at_clearing)) continue;
    // Crossing instants are interpolated between samples, so they do not depend on the output step.
    if (q_zero.is_null() && r[q] <= 0.0) {
      double tz = r[t];
      if (prev && (*prev)[q] > 0.0)
        tz = (*prev)[t] + (*prev)[q] / ((*prev)[q] - r[q]) * (r[t] - (*prev)[t]);
      q_zero = tz - ctx.clearing_s;
    }
    prev = &r;
    any_post = true;
    const bool inside = r[u] >= ctx.recovery_low_pu && r[u] <= ctx.recovery_high_pu;
    if (!inside) last_outside = r[t];
    outside_at_end = !inside;
    if (r[t] < ctx.clearing_s + ctx.meter_window_s - 1e-12) continue;
    umax = std::max(umax, r[u]);
    umin = std::min(umin, r[u]);
    qmax = std::max(qmax, r[q]);
    qmin = std::min(qmin, r[q]);
    pmin = std::min(pmin, r[p]);
  }
  json m;
  auto num = [&](double v) { return any_post && std::isfinite(v) ? json(v) : json(nullptr); };
  m["max_voltage_pu_post"] = num(umax);
  m["min_voltage_pu_post"] = num(umin);
  m["max_q_mvar_post"] = num(qmax);
  m["min_q_mvar_post"] = num(qmin);
  m["min_p_mw_post"] = num(pmin);
  m["q_zero_time_s"] = q_zero;
  m["delta_change_on_fault_deg"] =
      at_time(ts, t, d, ctx.clearing_s) - at_time(ts, t, d, ctx.fault_start_s);
  // Recovery: the first instant after which U_c stays inside the band until the end, interpolated
  // between the last sample outside and the first inside.
  if (!any_post || outside_at_end) {
    m["recovery_time_s"] = nullptr;
  } else if (last_outside <= ctx.clearing_s) {
    m["recovery_time_s"] = 0.0;
  } else {
    double t_in = last_outside;
    for (std::size_t i = 1; i < ts.rows.size(); ++i) {
      const auto &a = ts.rows[i - 1], &b = ts.rows[i];
      if (a[t] != last_outside) continue;
      const double level = a[u] < ctx.recovery_low_pu ? ctx.recovery_low_pu : ctx.recovery_high_pu;
      t_in = b[u] != a[u] ? a[t] + (level - a[u]) / (b[u] - a[u]) * (b[t] - a[t]) : b[t];
      break;
    }
    m["recovery_time_s"] = t_in - ctx.clearing_s;
  }
  // Synchronism: δ_c stays within ±180° of δ_c0 after clearing (no pole slip). `settled` says
  // whether the PLL has stopped turning by the end of the run (|ω_c| < 1 rad/s).
  double max_dev = 0.0;
  for (const auto& r : ts.rows)
    if (r[t] >= ctx.clearing_s) max_dev = std::max(max_dev, std::fabs(r[d] - ctx.delta0_deg));
  m["synchronism"] = max_dev < 180.0 ? "kept" : "lost";
  m["settled"] = std::fabs(ts.rows.back()[w]) < 1.0;
  if (ts.has("u_dc_pu")) {
    double mx = -inf;
    for (const auto& r : ts.rows) mx = std::max(mx, r[ts.col("u_dc_pu")]);
    m["max_udc_pu"] = mx;
  } else {
    m["max_udc_pu"] = nullptr;
  }
  return m;
}

}  // namespace ibrsim
