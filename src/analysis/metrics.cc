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
// What a meter with a trailing window of `window` seconds reads at each row of column c: the
// time average of the piecewise-linear signal over [t − window, t] (over [t_0, t] at the start).
std::vector<double> meter_readings(const TimeSeries& ts, std::size_t tc, std::size_t c,
                                   double window) {
  const auto& rows = ts.rows;
  const std::size_t n = rows.size();
  std::vector<double> integral(n, 0.0), out(n, 0.0);
  for (std::size_t i = 1; i < n; ++i)
    integral[i] =
        integral[i - 1] + 0.5 * (rows[i][c] + rows[i - 1][c]) * (rows[i][tc] - rows[i - 1][tc]);
  std::size_t j = 0;  // the last row at or before t − window
  for (std::size_t i = 0; i < n; ++i) {
    const double t = rows[i][tc], from = std::max(rows[0][tc], t - window);
    while (j + 1 < n && rows[j + 1][tc] <= from) ++j;
    // ∫ from t_j to `from` of the linear segment j -> j + 1.
    double at_from = integral[j];
    if (j + 1 < n && rows[j + 1][tc] > rows[j][tc]) {
      const double a = (from - rows[j][tc]) / (rows[j + 1][tc] - rows[j][tc]);
      const double x_from = rows[j][c] + a * (rows[j + 1][c] - rows[j][c]);
      at_from += 0.5 * (rows[j][c] + x_from) * (from - rows[j][tc]);
    }
    const double span = t - from;
    out[i] = span > 0.0 ? (integral[i] - at_from) / span : rows[i][c];
  }
  return out;
}

}  // namespace

nlohmann::json compute_metrics(const TimeSeries& ts, const MetricContext& ctx,
                               const std::string& prefix) {
  using nlohmann::json;
  const std::size_t t = ts.col("t_s"), u = ts.col(prefix + "u_pu"), p = ts.col(prefix + "p_mw"),
                    q = ts.col(prefix + "q_mvar"), d = ts.col(prefix + "delta_deg"),
                    w = ts.col(prefix + "omega_rad_s");
  const double inf = std::numeric_limits<double>::infinity();
  double umax = -inf, umin = inf, qmax = -inf, qmin = inf, pmin = inf;
  json q_zero = nullptr;
  double last_outside = ctx.clearing_s;
  bool any_post = false, outside_at_end = false;
  const std::vector<double>* prev = nullptr;
  // The extremes are meter readings: the series' own (EMT), or a one-cycle meter applied here
  // (phasors), from one window after the fault is gone.
  const double window = std::max(ctx.meter_window_s, ctx.extremes_window_s);
  const double extremes_from =
      std::max(ctx.clearing_s, std::isnan(ctx.interrupted_s) ? ctx.clearing_s : ctx.interrupted_s) +
      window;
  std::vector<double> mu, mp, mq;
  const bool apply_meter = ctx.extremes_window_s > ctx.meter_window_s && !ts.rows.empty();
  if (apply_meter) {
    mu = meter_readings(ts, t, u, ctx.extremes_window_s);
    mp = meter_readings(ts, t, p, ctx.extremes_window_s);
    mq = meter_readings(ts, t, q, ctx.extremes_window_s);
  }
  for (std::size_t i = 0; i < ts.rows.size(); ++i) {
    const auto& r = ts.rows[i];
    // "Post" starts after clearing. Of two rows at the clearing instant (before and after the
    // event), the second holds the post-clearing state.
    const bool second_at_clearing = r[t] == ctx.clearing_s && i > 0 && ts.rows[i - 1][t] == r[t];
    if (r[t] < ctx.clearing_s || (r[t] == ctx.clearing_s && !second_at_clearing)) continue;
    if (r[t] >= ctx.post_end_s) break;  // the next fault has started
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
    if (r[t] < extremes_from - 1e-12) continue;
    const double ru = apply_meter ? mu[i] : r[u], rp = apply_meter ? mp[i] : r[p],
                 rq = apply_meter ? mq[i] : r[q];
    umax = std::max(umax, ru);
    umin = std::min(umin, ru);
    qmax = std::max(qmax, rq);
    qmin = std::min(qmin, rq);
    pmin = std::min(pmin, rp);
  }
  json m;
  auto num = [&](double v) { return any_post && std::isfinite(v) ? json(v) : json(nullptr); };
  m["max_voltage_pu_post"] = num(umax);
  m["min_voltage_pu_post"] = num(umin);
  m["max_q_mvar_post"] = num(qmax);
  m["min_q_mvar_post"] = num(qmin);
  m["min_p_mw_post"] = num(pmin);
  m["q_zero_time_s"] = q_zero;
  // Undefined when the fault has not cleared within the run.
  const bool cleared_in_run = !ts.rows.empty() && ctx.clearing_s <= ts.rows.back()[t] + 1e-12;
  m["delta_change_on_fault_deg"] =
      cleared_in_run
          ? json(at_time(ts, t, d, ctx.clearing_s) - at_time(ts, t, d, ctx.fault_start_s))
          : json(nullptr);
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
  // A slip is a slip even if the fault is still applied; "undetermined" only when none occurred.
  double max_dev = 0.0;
  const std::vector<double>* last = nullptr;
  for (const auto& r : ts.rows) {
    if (r[t] >= ctx.post_end_s) break;
    last = &r;
    if (r[t] >= ctx.clearing_s) max_dev = std::max(max_dev, std::fabs(r[d] - ctx.delta0_deg));
  }
  m["synchronism"] = max_dev >= 180.0                    ? "lost"
                     : (ctx.faulted_at_end || !any_post) ? "undetermined"
                                                         : "kept";
  m["settled"] = last && std::fabs((*last)[w]) < 1.0;
  if (ts.has(prefix + "u_dc_pu")) {
    const std::size_t c = ts.col(prefix + "u_dc_pu");
    double mx = -inf;
    for (const auto& r : ts.rows) mx = std::max(mx, r[c]);
    m["max_udc_pu"] = mx;
  } else {
    m["max_udc_pu"] = nullptr;
  }
  // The sequence voltages at the end of the fault (an unbalanced fault in the RMS engine): the
  // last sample inside (fault start, clearing).
  if (ts.has(prefix + "u1_pu") && ts.has(prefix + "u2_pu")) {
    const std::size_t c1 = ts.col(prefix + "u1_pu"), c2 = ts.col(prefix + "u2_pu");
    const std::vector<double>* on = nullptr;
    for (const auto& r : ts.rows)
      if (r[t] > ctx.fault_start_s && r[t] < ctx.clearing_s) on = &r;
    m["u1_on_fault_pu"] = on ? json((*on)[c1]) : json(nullptr);
    m["u2_on_fault_pu"] = on ? json((*on)[c2]) : json(nullptr);
  }
  // The largest negative-sequence current (converter base) from the fault's start to the end of
  // the metrics' window (before the start, EMT's one-cycle DFT is still filling its first cycle).
  if (ts.has(prefix + "i2_pu")) {
    const std::size_t c = ts.col(prefix + "i2_pu");
    double mx = 0.0;
    for (const auto& r : ts.rows)
      if (r[t] >= ctx.fault_start_s && r[t] < ctx.post_end_s) mx = std::max(mx, r[c]);
    m["max_i2_pu"] = mx;
  }
  return m;
}

}  // namespace ibrsim
