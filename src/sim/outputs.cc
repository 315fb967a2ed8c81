#include "sim/outputs.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "analysis/metrics.h"
#include "core/error.h"
#include "core/memory.h"
#include "core/text.h"

namespace ibrsim {

OutputLayout::OutputLayout(const Scenario& s, const DeviceSet& d, const std::string& converter,
                           bool sequence_channels) {
  // A scenario without converters (motors and sources alone) has no top-level metrics.
  if (!s.converters.empty() || !converter.empty()) {
    const GflConverterParams& sel = s.select_converter(converter);
    selected_ = static_cast<std::size_t>(&sel - s.converters.data());
    selected_name_ = sel.name;
  }
  const bool unprefixed = selected_ != kNone && (!converter.empty() || s.converters.size() == 1);
  columns_ = {"t_s"};
  // The unprefixed block: its sources are filled in below, once the device columns are known.
  std::vector<std::pair<std::string, std::string>> block;  // (column, source column)
  if (unprefixed) {
    const Device& c = *d.converters[selected_];
    for (const auto& ch : c.channels())
      if (ch.name != "i_pu") block.emplace_back(ch.name, c.name() + "." + ch.name);
    for (const InductionMotor* m : d.motors)
      for (const char* ch : {"slip", "speed_pu"})
        block.emplace_back("motor_" + m->name() + "_" + ch, m->name() + "." + ch);
  }
  for (const auto& [col, src] : block) columns_.push_back(col);
  std::vector<bool> disc(columns_.size(), false), met(columns_.size(), false);
  for (const auto& dev : d.all) {
    device_col_.push_back(columns_.size());
    for (const auto& ch : dev->channels()) {
      columns_.push_back(dev->name() + "." + ch.name);
      disc.push_back(ch.discrete);
      met.push_back(ch.metered);
    }
  }
  if (std::any_of(s.faults.begin(), s.faults.end(), [](const auto& f) { return !f.balanced(); })) {
    for (const FaultParams& f : s.faults) {
      fault_col_.push_back(f.open_conductor() ? 0 : columns_.size());
      if (f.open_conductor()) continue;
      for (const auto& dev : d.all)
        if (dev->name() == f.name)
          throw InputError(s.where("fault." + f.name), "fault." + f.name,
                           fmt::format("the fault '{}' has the name of a device: its channels "
                                       "({}.i_a_pu, ...) would be the device's; rename one",
                                       f.name, f.name));
      for (const char* ch : {".i_a_pu", ".i_b_pu", ".i_c_pu"}) {
        columns_.push_back(f.name + ch);
        disc.push_back(false);
        met.push_back(true);
      }
    }
    if (sequence_channels) {
      seq_col_ = columns_.size();
      for (const auto& dev : d.all)
        for (const char* ch : {".u1_pu", ".u2_pu", ".u0_pu", ".i1_pu", ".i2_pu", ".i_peak_pu",
                               ".i2_lead_deg"}) {
          columns_.push_back(dev->name() + ch);
          disc.push_back(false);
          met.push_back(true);
        }
    }
  }
  for (std::size_t b = 0; b < block.size(); ++b) {
    const auto it = std::find(columns_.begin(), columns_.end(), block[b].second);
    IBRSIM_CHECK(it != columns_.end(), "unprefixed column without a source");
    const auto src = static_cast<std::size_t>(it - columns_.begin());
    unprefixed_.emplace_back(1 + b, src);
    disc[1 + b] = disc[src];
    met[1 + b] = met[src];
  }
  discrete_ = disc;
  metered_ = met;
  choose(s, d);
}

void OutputLayout::choose(const Scenario& s, const DeviceSet& d) {
  const std::size_t n_base = columns_.size();
  std::vector<bool> written(n_base, false), required(n_base, false);
  auto mark = [&](std::vector<bool>& set, const std::string& name) {
    const auto it = std::find(columns_.begin(), columns_.end(), name);
    if (it != columns_.end()) set[static_cast<std::size_t>(it - columns_.begin())] = true;
  };
  // What the summary, cct and analyze read: t_s, the unprefixed block, the converters' and
  // machines' channels named here, the motors' slips.
  required[0] = true;
  for (const auto& [col, src] : unprefixed_) required[col] = true;
  for (const GflConverter* c : d.converters) {
    for (const auto& ch : c->channels()) mark(required, c->name() + "." + ch.name);
    if (seq_col_ != 0)  // the summary's on-fault U1 and U2
      for (const char* ch : {".u1_pu", ".u2_pu", ".i2_pu"}) mark(required, c->name() + ch);
  }
  for (const InductionMotor* m : d.motors) mark(required, m->name() + ".slip");
  for (const SyncMachine* m : d.machines)
    for (const char* ch : {".delta_deg", ".speed_pu"}) mark(required, m->name() + ch);

  const std::vector<std::string>& patterns = s.output.channels;
  std::vector<bool> bus_written;  // per bus channel of buses_, two per bus
  if (!patterns.empty()) {
    const std::string key = s.output.option.empty() ? "output.channels" : s.output.option;
    const InputLocation where = s.output.option.empty() ? s.where(key) : InputLocation{};
    if (d.all.empty())
      throw InputError(where, key,
                       "the scenario has no devices (converters, motors, machines), so no "
                       "channels to choose");
    // The bus channels that may be asked for, by bus.
    std::vector<std::string> bus_names;
    for (const auto& b : s.network.buses)
      for (const char* ch : {".u_pu", ".angle_deg"}) bus_names.push_back("bus." + b.name + ch);
    std::vector<bool> bus_chosen(bus_names.size(), false);
    for (const auto& p : patterns) {
      // The reader refuses these in a file; the command line and Python come here alone.
      if (p.find_first_not_of(" \t") == std::string::npos)
        throw InputError(where, key, "expected a non-empty pattern");
      bool any = false;
      for (std::size_t c = 0; c < n_base; ++c)
        if (glob_match(p, columns_[c])) any = written[c] = true;
      for (std::size_t c = 0; c < bus_names.size(); ++c)
        if (glob_match(p, bus_names[c])) any = bus_chosen[c] = true;
      if (!any) {
        std::vector<std::string> names(columns_.begin() + 1, columns_.end());
        names.insert(names.end(), bus_names.begin(), bus_names.end());
        throw InputError(where, key,
                         fmt::format("the pattern \"{}\" matches no channel; the closest: {} "
                                     "(`*` and `?` match any text and any one character)",
                                     printable(p), join(nearest_matches(p, names, 3))));
      }
    }
    written[0] = true;
    for (std::size_t b = 0; b < s.network.buses.size(); ++b)
      if (bus_chosen[2 * b] || bus_chosen[2 * b + 1]) {
        buses_.push_back(b);
        bus_written.push_back(bus_chosen[2 * b]);
        bus_written.push_back(bus_chosen[2 * b + 1]);
      }
  } else if (d.all.size() > kDefaultAllDevices) {
    written = required;
    for (const InductionMotor* m : d.motors) {
      const auto it = std::find(columns_.begin(), columns_.end(), m->name() + ".slip");
      written[static_cast<std::size_t>(it - columns_.begin())] = false;
    }
    for (const auto& [col, src] : unprefixed_) written[col] = columns_[col].rfind("motor_", 0) != 0;
    for (std::size_t c : fault_col_)
      if (c != 0)
        for (std::size_t k = c; k < c + 3; ++k) written[k] = true;
  } else {
    written.assign(n_base, true);
  }
  // The bus channels: magnitude (a meter reading in EMT) and angle (instantaneous, never
  // interpolated across its ±180° wrap).
  bus_col_ = columns_.size();
  for (std::size_t b : buses_) {
    columns_.push_back("bus." + s.network.buses[b].name + ".u_pu");
    columns_.push_back("bus." + s.network.buses[b].name + ".angle_deg");
    discrete_.push_back(false);
    discrete_.push_back(true);
    metered_.push_back(true);
    metered_.push_back(false);
  }
  written.insert(written.end(), bus_written.begin(), bus_written.end());
  required.resize(columns_.size(), false);
  bool all_written = true;
  for (std::size_t c = 0; c < columns_.size(); ++c)
    if (written[c] || required[c]) {
      if (!written[c]) all_written = false;
      recorded_.push_back(c);
    }
  if (!all_written)
    for (std::size_t k = 0; k < recorded_.size(); ++k)
      if (written[recorded_[k]]) written_.push_back(k);
}

std::vector<std::string> OutputLayout::recorded_names() const {
  std::vector<std::string> out;
  out.reserve(recorded_.size());
  for (std::size_t c : recorded_) out.push_back(columns_[c]);
  return out;
}

std::vector<double> OutputLayout::gather(const std::vector<double>& row) const {
  std::vector<double> out(recorded_.size());
  for (std::size_t k = 0; k < recorded_.size(); ++k) out[k] = row[recorded_[k]];
  return out;
}

void OutputLayout::fill_unprefixed(std::vector<double>& row) const {
  for (const auto& [col, src] : unprefixed_) row[col] = row[src];
}

AngleReference::AngleReference(const Scenario& s, const std::vector<std::string>& columns) {
  for (const auto& m : s.machines) {
    const auto it = std::find(columns.begin(), columns.end(), m.name + ".delta_deg");
    IBRSIM_CHECK(it != columns.end(), "a machine without its delta_deg column");
    col_.push_back(static_cast<std::size_t>(it - columns.begin()));
    weight_.push_back(m.machine.h_s * m.s_mva);
    total_ += weight_.back();
  }
  coi_ = s.network.sources.empty() && !col_.empty();
}

double AngleReference::operator()(const std::vector<double>& row) const {
  if (!coi_) return 0.0;
  double sum = 0.0;
  for (std::size_t k = 0; k < col_.size(); ++k) sum += weight_[k] * row[col_[k]];
  return sum / total_;
}

void reserve_series(const Scenario& s, TimeSeries& series, std::uint64_t waveform_rows,
                    TimeSeries* waveforms) {
  const SimulationParams& sim = s.simulation;
  // The grid's rows, the end instant, and the states right after each fault event and a few
  // more (the RMS engine's event rows: restarts at roots, counted generously).
  const auto grid_rows =
      static_cast<std::uint64_t>(std::floor(sim.t_end_s / sim.output_step_s)) + 2;
  const std::uint64_t rows = grid_rows + 4 * s.faults.size() + 64;
  const std::size_t columns = series.columns.size();
  // The series; its merge with the event rows (a row pointer each) and the metrics' columns
  // (at most ten doubles a row at once); the waveforms.
  const std::uint64_t need =
      series_bytes(rows, columns) + rows * (24 + 80) + series_bytes(waveform_rows, 7);
  const MemoryBudget budget = memory_budget();
  if (need > budget.bytes) {
    std::string what = fmt::format("{} rows × {} columns", rows, columns);
    if (waveform_rows > 0) what += fmt::format(" and {} waveform rows", waveform_rows);
    throw InputError(
        s.where("simulation.output_step_s"), "simulation.output_step_s",
        fmt::format("the run's time series would hold {} ({}) in memory, more than the {} this "
                    "process may still take ({}): raise output_step_s (now {} s), shorten "
                    "t_end_s (now {} s){}",
                    what, format_bytes(need), format_bytes(budget.bytes), budget.limit,
                    sim.output_step_s, sim.t_end_s,
                    waveform_rows > 0 ? " or leave out --waveforms" : ""));
  }
  series.rows.reserve(rows);
  if (waveforms) waveforms->rows.reserve(waveform_rows);
}

void throw_out_of_memory(double t_s, const TimeSeries& series, const char* what) {
  throw NumericalError(
      t_s,
      fmt::format("{} rows × {} columns held, {}", series.rows.size(), series.columns.size(),
                  format_bytes(series_bytes(series.rows.size(), series.columns.size()))),
      fmt::format("out of memory storing a row of {}", what));
}

nlohmann::json summarize(const Scenario& s, const DeviceSet& d, const OutputLayout& layout,
                         const TimeSeries& series, double meter_window_s,
                         const std::vector<double>& interrupted_s) {
  using nlohmann::json;
  const double t_end = series.rows.empty() ? 0.0 : series.rows.back()[0];
  // A fault applied before t and not cleared by t.
  auto applied_at = [&](double t) {
    for (const auto& f : s.faults)
      if (f.start_s < t && f.clearing_s() > t) return true;
    return false;
  };
  json faults = json::object();
  for (std::size_t fi = 0; fi < s.faults.size(); ++fi) {
    const FaultParams& f = s.faults[fi];
    json j = {{"bus", s.network.buses[f.bus].name},
              {"start_s", f.start_s},
              {"clearing_s", f.clearing_s()},
              {"cleared", f.clearing_s() <= t_end + 1e-12}};
    if (f.open_conductor()) j["branch"] = s.network.branches[f.branch].name;
    if (fi < interrupted_s.size() && !std::isnan(interrupted_s[fi]))
      j["interrupted_s"] = interrupted_s[fi];
    faults[f.name] = j;
  }
  // The converters' δ_c metrics against the run's angle reference (AngleReference).
  const AngleReference reference(s, series.columns);
  // Only t_s and the converters' own columns are copied (the metrics read nothing else), so a
  // large series is not held twice.
  TimeSeries against_coi;
  if (reference.centre_of_inertia()) {
    std::vector<std::size_t> keep = {series.col("t_s")}, dcols;
    against_coi.columns = {"t_s"};
    for (const GflConverter* c : d.converters) {
      const std::string prefix = c->name() + ".";
      for (std::size_t i = 0; i < series.columns.size(); ++i)
        if (series.columns[i].rfind(prefix, 0) == 0) {
          if (series.columns[i] == prefix + "delta_deg") dcols.push_back(keep.size());
          keep.push_back(i);
          against_coi.columns.push_back(series.columns[i]);
        }
    }
    const double ref0 = reference(series.rows.front());
    against_coi.rows.reserve(series.rows.size());
    for (const auto& r : series.rows) {
      std::vector<double> k(keep.size());
      for (std::size_t i = 0; i < keep.size(); ++i) k[i] = r[keep[i]];
      const double shift = reference(r) - ref0;
      for (std::size_t i : dcols) k[i] -= shift;
      against_coi.rows.push_back(std::move(k));
    }
  }
  const TimeSeries& conv_series = reference.centre_of_inertia() ? against_coi : series;
  json converters = json::object();
  json top;
  for (std::size_t c = 0; c < d.converters.size(); ++c) {
    const GflConverter& conv = *d.converters[c];
    const std::string prefix = conv.name() + ".";
    json per_fault = json::object();
    json first;
    for (std::size_t fi = 0; fi < s.faults.size(); ++fi) {
      const FaultParams& f = s.faults[fi];
      MetricContext mc;
      mc.fault_start_s = f.start_s;
      mc.clearing_s = f.clearing_s();
      // The window ends where the next fault starts.
      for (const auto& g : s.faults)
        if (g.start_s > f.start_s) mc.post_end_s = std::min(mc.post_end_s, g.start_s);
      mc.faulted_at_end = applied_at(std::min(mc.post_end_s, t_end));
      mc.delta0_deg = rad_to_deg(conv.delta0_rad());
      mc.meter_window_s = meter_window_s;
      mc.extremes_window_s = 1.0 / s.base.f_hz;
      // The recovery band [0.9, 1.1] moves with the LVRT levels (a dip measured against U_0).
      mc.recovery_low_pu += conv.lvrt_shift_pu();
      mc.recovery_high_pu += conv.lvrt_shift_pu();
      if (fi < interrupted_s.size()) mc.interrupted_s = interrupted_s[fi];
      json m = compute_metrics(conv_series, mc, prefix);
      if (fi == 0) first = m;
      per_fault[f.name] = m;
    }
    if (s.faults.empty()) {
      // No fault: the metrics over the whole run (post = from t = 0).
      MetricContext mc;
      mc.delta0_deg = rad_to_deg(conv.delta0_rad());
      mc.meter_window_s = meter_window_s;
      mc.extremes_window_s = 1.0 / s.base.f_hz;
      mc.recovery_low_pu += conv.lvrt_shift_pu();
      mc.recovery_high_pu += conv.lvrt_shift_pu();
      first = compute_metrics(conv_series, mc, prefix);
    }
    json entry = first;
    entry["bus"] = s.network.buses[conv.bus()].name;
    entry["strategy"] = to_string(conv.params().lvrt.strategy);
    entry["lvrt_reference"] = to_string(conv.lvrt_reference());
    entry["u_low_in_force_pu"] = conv.params().lvrt.u_low_pu;
    entry["faults"] = per_fault;
    converters[conv.name()] = entry;
    if (c == layout.selected()) top = first;
  }
  json motors = json::object();
  for (const InductionMotor* m : d.motors) {
    const std::size_t sc = series.col(m->name() + ".slip");
    double max_slip = -std::numeric_limits<double>::infinity();
    for (const auto& r : series.rows) max_slip = std::max(max_slip, r[sc]);
    motors[m->name()] = {{"bus", s.network.buses[m->bus()].name},
                         {"max_slip", max_slip},
                         {"stalled", max_slip >= 1.0 - 1e-9},
                         {"final_slip", series.rows.back()[sc]}};
  }
  // Machines: each rotor angle against the network's reference (the infinite bus, or the centre
  // of inertia above); a pole slip is a swing of more than 180° from its initial value. A
  // slipping machine makes the run's synchronism "lost".
  json machines = json::object();
  if (!d.machines.empty()) {
    const std::vector<std::size_t>& col = reference.machine_columns();
    const double ref0 = reference(series.rows.front());
    std::vector<double> swing(col.size(), 0.0), speed_dev(col.size(), 0.0);
    std::vector<std::size_t> speed;
    for (const SyncMachine* m : d.machines) speed.push_back(series.col(m->name() + ".speed_pu"));
    bool lost = false;
    for (const auto& r : series.rows) {
      const double ref = reference(r);
      for (std::size_t k = 0; k < col.size(); ++k) {
        const double rel = (r[col[k]] - ref) - (series.rows.front()[col[k]] - ref0);
        swing[k] = std::max(swing[k], std::fabs(rel));
        speed_dev[k] = std::max(speed_dev[k], std::fabs(r[speed[k]] - 1.0));
      }
    }
    for (std::size_t k = 0; k < col.size(); ++k) {
      const SyncMachine* m = d.machines[k];
      const bool slipped = swing[k] > 180.0;
      lost = lost || slipped;
      machines[m->name()] = {
          {"bus", s.network.buses[m->bus()].name},
          {"max_angle_swing_deg", swing[k]},
          {"max_speed_deviation_pu", speed_dev[k]},
          {"pole_slip", slipped},
          {"reference", reference.centre_of_inertia() ? "centre of inertia" : "infinite bus"}};
    }
    top["machines_synchronism"] = lost ? "lost" : "kept";
    if (lost || !top.contains("synchronism")) top["synchronism"] = lost ? "lost" : "kept";
  }
  top["converters"] = converters;
  top["faults"] = faults;
  top["motors"] = motors;
  top["machines"] = machines;
  return top;
}

}  // namespace ibrsim
