#include "studies/sweep.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <sstream>
#include <system_error>
#include <thread>
#include <tuple>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "analysis/domain.h"
#include "core/error.h"
#include "core/text.h"
#include "io/csv.h"
#include "io/hdf5_table.h"
#include "io/output.h"
#include "io/toml_reader.h"
#include "studies/analyze.h"
#include "studies/domain_study.h"
#include "studies/powerflow.h"
#include "studies/simulate.h"
#include "studies/smallsignal.h"

namespace ibrsim {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string> kSimulateColumns = {"delta_change_on_fault_deg",
                                                   "max_voltage_pu_post",
                                                   "min_voltage_pu_post",
                                                   "max_q_mvar_post",
                                                   "min_q_mvar_post",
                                                   "min_p_mw_post",
                                                   "q_zero_time_s",
                                                   "recovery_time_s",
                                                   "max_udc_pu",
                                                   "synchronism"};

// A TOML value as --set value text (and as the table shows it).
std::string value_text(const toml::node& n, const std::string& file, const std::string& key) {
  const int line = static_cast<int>(n.source().begin.line);
  if (const auto* i = n.as_integer()) return fmt::format("{}", i->get());
  if (const auto* d = n.as_floating_point()) {
    if (!std::isfinite(d->get()))
      throw InputError({file, line, {}}, key, "expected a finite number");
    return number_text(d->get());
  }
  if (const auto* b = n.as_boolean()) return b->get() ? "true" : "false";
  if (const auto* s = n.as_string()) {
    std::string out = "\"";
    for (char c : s->get()) {
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
        throw InputError({file, line, {}}, key, "a value with a control character");
      if (c == '"' || c == '\\') out.push_back('\\');
      out.push_back(c);
    }
    return out + "\"";
  }
  if (const auto* a = n.as_array()) {
    std::string out = "[";
    for (std::size_t k = 0; k < a->size(); ++k) {
      if (k) out += ", ";
      out += value_text(*a->get(k), file, key);
    }
    return out + "]";
  }
  throw InputError({file, line, {}}, key,
                   "expected a list of values or a range { from, to, num [, scale] }");
}

// The table shows a string value without its quotes.
std::string shown(const std::string& set_value) {
  if (set_value.size() >= 2 && set_value.front() == '"' && set_value.back() == '"') {
    std::string out;
    for (std::size_t i = 1; i + 1 < set_value.size(); ++i) {
      if (set_value[i] == '\\' && i + 2 < set_value.size()) ++i;
      out.push_back(set_value[i]);
    }
    return out;
  }
  return set_value;
}

// splitmix64: a counter-based generator, so that every point's sample is computed on its own
// (the same whatever the thread that computes it).
std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
double unit(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  const std::uint64_t r = mix(mix(mix(seed) ^ a) ^ (b * 0xD1B54A32D192ED03ull));
  return static_cast<double>(r >> 11) * 0x1.0p-53;  // [0, 1)
}

// The stratum of point `index` on axis `axis` of a Latin hypercube of n points: a keyed
// bijection of [0, n), computed per point (no permutation in memory: a list of 1e7 strata per
// axis cost 40 MB an axis, and 80 axes 3 GB and 30 s before the sweep started; a fuzz finding).
// A 4-round Feistel network on the smallest even number of bits that holds n, with cycle
// walking: an image of n or more is mapped again, which ends (the cycle through `index` returns
// to it) and keeps the map a bijection of [0, n). Integer arithmetic only: the same strata on
// every platform.
std::uint64_t lhs_stratum(std::uint64_t seed, std::uint64_t axis, std::uint64_t index,
                          std::uint64_t n) {
  unsigned bits = 2;
  while ((std::uint64_t{1} << bits) < n) bits += 2;
  const unsigned half = bits / 2;
  const std::uint64_t mask = (std::uint64_t{1} << half) - 1;
  const std::uint64_t key = mix(mix(seed) ^ (0xA5A5 + axis));
  std::uint64_t i = index;
  do {
    std::uint64_t l = i >> half, r = i & mask;
    for (std::uint64_t round = 0; round < 4; ++round) {
      const std::uint64_t f = mix(key ^ (round << 40) ^ r) & mask;
      const std::uint64_t t = l ^ f;
      l = r;
      r = t;
    }
    i = (l << half) | r;
  } while (i >= n);
  return i;
}

double from_unit(const SweepAxis& a, double u) {
  if (a.log_scale) return a.from * std::pow(a.to / a.from, u);
  return a.from + u * (a.to - a.from);
}

// A range axis { from, to, num [, scale] }, or under sampling { from, to [, scale] }.
void read_range(TableReader t, SweepAxis& axis, bool sampled) {
  axis.from = t.number("from");
  axis.to = t.number("to");
  const std::string scale = t.choice("scale", {"linear", "log"}, "linear");
  axis.log_scale = scale == "log";
  if (axis.log_scale && !(axis.from > 0.0 && axis.to > 0.0))
    t.fail("from", "a log range needs from > 0 and to > 0");
  if (sampled) {
    if (t.has("num"))
      t.fail("num", "a sampled sweep draws its points ([sampling] points); remove num");
    t.finish();
    return;
  }
  const double num = t.number("num");
  if (!(num >= 1.0 && num <= 1e7 && num == std::floor(num)))
    t.fail("num", fmt::format("expected a whole number of levels from 1 to 1e7, got {}", num));
  t.finish();
  const long n = static_cast<long>(num);
  if (n == 1 && axis.from != axis.to)
    t.fail("num", "one level of a range from != to: give num >= 2, or a list");
  axis.num = n;  // the levels are computed when asked for (axis_level): no list in memory
}

// The axes, flattening dotted keys written unquoted ([axes] converter.gfl.pll.kp = ...): a
// table with `from` is a range, any other table a level of the key.
void read_axes(const toml::table& table, const std::string& prefix, const std::string& file,
               const std::shared_ptr<ReadContext>& ctx, bool sampled, std::vector<SweepAxis>& out) {
  for (const auto& [k, node] : table) {
    const std::string key =
        prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    const int line = static_cast<int>(node.source().begin.line);
    if (const auto* t = node.as_table()) {
      if (!t->contains("from")) {
        read_axes(*t, key, file, ctx, sampled, out);
        continue;
      }
      SweepAxis axis;
      axis.key = key;
      axis.line = line;
      axis.column = static_cast<int>(node.source().begin.column);
      read_range(TableReader(*t, "axes." + key, ctx), axis, sampled);
      out.push_back(std::move(axis));
      continue;
    }
    const auto* a = node.as_array();
    if (!a)
      throw InputError({file, line, {}}, "axes." + key,
                       "expected a list of values or a range { from, to, num [, scale] }");
    if (sampled)
      throw InputError({file, line, {}}, "axes." + key,
                       "a sampled sweep needs ranges { from, to [, scale] }, not a list");
    if (a->empty()) throw InputError({file, line, {}}, "axes." + key, "an empty list of values");
    SweepAxis axis;
    axis.key = key;
    axis.line = line;
    axis.column = static_cast<int>(node.source().begin.column);
    for (const auto& v : *a) axis.values.push_back(value_text(v, file, "axes." + key));
    out.push_back(std::move(axis));
  }
}

std::vector<std::string> point_overrides(const SweepSpec& spec, long index) {
  std::vector<std::string> o = spec.fixed_overrides;
  const auto values = sweep_point_values(spec, index);
  for (std::size_t a = 0; a < spec.axes.size(); ++a)
    o.push_back(spec.axes[a].key + "=" + values[a]);
  return o;
}

std::vector<std::string> result_columns(const SweepSpec& spec) {
  if (spec.study == "simulate") return kSimulateColumns;
  if (spec.study == "cct") return {"cct_s", "lo_s", "hi_s", "simulations"};
  if (spec.study == "domain") {
    if (spec.domain_method == "both") return {"area_reverse", "area_grid"};
    return {"area_fraction"};
  }
  if (spec.study == "powerflow")
    return {"iterations", "max_mismatch_pu", "min_vm_pu",  "min_vm_bus",     "max_vm_pu",
            "max_vm_bus", "loss_mw",         "slack_p_mw", "gens_at_q_limit"};
  if (spec.study == "smallsignal")
    return {"least_damping_ratio", "max_real_part", "least_damped_frequency_hz", "stable"};
  return {"fault_class", "tendency", "delta_change_deg"};  // analyze
}

// The small-signal row: the least-damped mode (zero modes left out), the largest real part,
// stable or not; where the point has no equilibrium (on_fault), `stable` says so and the
// numbers are empty.
std::vector<std::string> small_signal_fields(const SweepSpec& spec, const Scenario& s) {
  SmallSignalOptions o;
  o.at = spec.smallsignal_at;
  o.fault = spec.fault;
  o.modes = 1;
  o.naming = OptionNaming::kPython;
  const SmallSignalResult r = small_signal(s, o);
  if (r.eigen.modes.empty()) return {"", "", "", "no_equilibrium"};
  double max_re = -std::numeric_limits<double>::infinity();
  for (const Mode& m : r.eigen.modes)
    if (!m.zero) max_re = std::max(max_re, m.lambda.real());
  if (r.least.empty()) return {"", "", "", "true"};  // zero modes only
  const Mode& m = r.eigen.modes[static_cast<std::size_t>(r.least.front())];
  return {number_text(m.damping_ratio), number_text(max_re), number_text(m.frequency_hz),
          max_re < 0.0 ? "true" : "false"};
}

// The power flow's row: a flow that does not converge is a numerical_error row.
std::vector<std::string> power_flow_fields(const Scenario& s) {
  const PowerFlowStudy st = power_flow_study(s);
  if (!st.result.converged) throw_not_converged(st);
  const auto& c = st.system;
  const auto& r = st.result;
  std::size_t lo = 0, hi = 0;
  bool any = false;
  for (std::size_t i = 0; i < c.buses.size(); ++i) {
    if (r.bus_types[i] == PfBusType::kIsolated) continue;
    if (!any || r.vm_pu[i] < r.vm_pu[lo]) lo = i;
    if (!any || r.vm_pu[i] > r.vm_pu[hi]) hi = i;
    any = true;
  }
  double slack_p = 0.0;
  int at_limit = 0;
  for (std::size_t g = 0; g < c.generators.size(); ++g) {
    if (r.bus_types[c.generators[g].bus] == PfBusType::kSlack) slack_p += r.gen_p_mw[g];
    at_limit += r.gen_at_q_limit[g] ? 1 : 0;
  }
  return {fmt::format("{}", r.iterations), number_text(r.max_mismatch_pu),
          number_text(r.vm_pu[lo]),        fmt::format("{}", c.buses[lo].id),
          number_text(r.vm_pu[hi]),        fmt::format("{}", c.buses[hi].id),
          number_text(r.loss_mw),          number_text(slack_p),
          fmt::format("{}", at_limit)};
}

std::string json_field(const nlohmann::json& j) {
  if (j.is_null()) return "";
  if (j.is_string()) return j.get<std::string>();
  if (j.is_number_float()) return number_text(j.get<double>());
  if (j.is_boolean()) return j.get<bool>() ? "true" : "false";
  return j.dump();
}

// The study's result fields at one scenario, and whether synchronism was lost.
std::vector<std::string> run_study(const SweepSpec& spec, const Scenario& s, bool& lost) {
  std::vector<std::string> out;
  if (spec.study == "simulate") {
    SimulateOptions o;
    o.engine = spec.engine;
    o.converter = spec.converter;
    const SimulationResult r = simulate(s, o);
    for (const auto& k : kSimulateColumns)
      out.push_back(r.summary.contains(k) ? json_field(r.summary[k]) : "");
    lost = r.summary.value("synchronism", "") == "lost";
  } else if (spec.study == "cct") {
    CctOptions o = spec.cct;
    o.threads = 1;  // the sweep's threads share the points (the probes are the same either way)
    const CctResult r = critical_clearing_time(s, o);
    out = {r.cct_s ? number_text(*r.cct_s) : "", number_text(r.lo_s), number_text(r.hi_s),
           fmt::format("{}", r.simulations)};
  } else if (spec.study == "domain") {
    DomainOptions o;
    o.converter = spec.converter;
    o.method = spec.domain_method == "grid"   ? DomainMethod::kGrid
               : spec.domain_method == "both" ? DomainMethod::kBoth
                                              : DomainMethod::kReverse;  // read as a choice
    o.grid_points = spec.domain_grid_points;
    o.threads = 1;
    const DomainResult r = domain_study(s, o);
    if (r.area_reverse) out.push_back(number_text(*r.area_reverse));
    if (r.area_grid) out.push_back(number_text(*r.area_grid));
  } else if (spec.study == "powerflow") {
    out = power_flow_fields(s);
  } else if (spec.study == "smallsignal") {
    out = small_signal_fields(spec, s);
  } else {
    AnalyzeOptions o;
    o.converter = spec.converter;
    o.fault = spec.fault;
    const AnalysisResult r = analyze(s, o);
    const nlohmann::json& f = r.report["fault"];
    out = {f.is_object() ? json_field(f.value("class", nlohmann::json())) : "",
           json_field(r.report.value("tendency", nlohmann::json())),
           f.is_object() ? json_field(f.value("delta_change_deg", nlohmann::json())) : ""};
  }
  return out;
}

}  // namespace

SweepSpec parse_sweep(const std::string& text, const std::string& path,
                      const std::vector<std::string>& overrides) {
  SweepSpec spec;
  spec.file = path;
  const toml::table root = parse_toml_text(text, path);
  auto ctx = std::make_shared<ReadContext>();
  ctx->file = path;
  TableReader r(root, "", ctx);
  spec.scenario_name = r.string("scenario");
  spec.study = r.choice(
      "study", {"simulate", "cct", "domain", "analyze", "powerflow", "smallsignal"}, "simulate");
  spec.zip = r.choice("combine", {"product", "zip"}, "product") == "zip";
  if (r.has("set")) spec.fixed_overrides = r.string_array("set");
  spec.fixed_overrides.insert(spec.fixed_overrides.end(), overrides.begin(), overrides.end());
  r.accept("axes");
  r.accept("sampling");
  r.accept("options");
  if (r.has_table("sampling")) {
    TableReader t = r.table("sampling");
    spec.sampling = t.choice("method", {"random", "lhs"}, "random");
    const double n = t.number("points");
    if (!(n >= 1.0 && n <= 1e7 && n == std::floor(n)))
      t.fail("points", fmt::format("expected a whole number from 1 to 1e7, got {}", n));
    spec.samples = static_cast<long>(n);
    const double seed = t.number_or("seed", 1.0);
    if (!(seed >= 0.0 && seed <= 9e15 && seed == std::floor(seed)))
      t.fail("seed", fmt::format("expected a whole number from 0 to 9e15, got {}", seed));
    spec.seed = static_cast<std::uint64_t>(seed);
    t.finish();
  }
  if (r.has_table("options")) {
    TableReader t = r.table("options");
    spec.engine = t.choice("engine", {"rms", "emt"}, "rms");
    spec.converter = t.string_or("converter", "");
    spec.fault = t.string_or("fault", "");
    spec.cct.engine = spec.engine;
    spec.cct.converter = spec.converter;
    spec.cct.fault = spec.fault;
    spec.cct.criterion = t.string_or("criterion", spec.cct.criterion);
    spec.cct.tol_s = t.positive_or("tol_s", spec.cct.tol_s);
    spec.cct.max_s = t.positive_or("max_s", spec.cct.max_s);
    const double probes = t.number_or("probes", spec.cct.probes);
    if (!(probes >= 1.0 && probes <= 64.0 && probes == std::floor(probes)))
      t.fail("probes", fmt::format("expected a whole number from 1 to 64, got {}", probes));
    spec.cct.probes = static_cast<int>(probes);
    spec.cct.naming = OptionNaming::kPython;  // named as the keys of [options]
    spec.domain_method = t.choice("method", {"reverse", "grid", "both"}, "reverse");
    const double gp = t.number_or("grid_points", 201.0);
    if (!(gp >= 3.0 && gp <= 5001.0 && gp == std::floor(gp)))
      t.fail("grid_points", fmt::format("expected a whole number from 3 to 5001, got {}", gp));
    spec.domain_grid_points = static_cast<int>(gp);
    spec.smallsignal_at = t.string_or("at", "pre_fault");
    const std::string& at = spec.smallsignal_at;
    if (at != "pre_fault" && at != "on_fault" && at != "post_fault" && at.rfind("t=", 0) != 0)
      t.fail("at", fmt::format("expected pre_fault, on_fault, post_fault or t=SECONDS, got \"{}\"",
                               printable(at)));
    t.finish();
  }
  spec.options_where = r.location_of("options");
  r.finish();
  if (spec.study == "cct") {
    try {
      check_cct_options(spec.cct);
    } catch (const InputError& e) {
      throw InputError(spec.options_where, "options." + e.key(), e.message());
    }
  }

  const toml::table* axes = root["axes"].as_table();
  if (!axes || axes->empty())
    throw InputError({path, 0, {}}, "axes",
                     "a sweep needs an [axes] table with at least one key, e.g. "
                     "\"converter.gfl.pll.kp\" = { from = 10.0, to = 40.0, num = 4 }");
  read_axes(*axes, "", path, ctx, !spec.sampling.empty(), spec.axes);
  // toml++ keeps a table's keys sorted; the axes keep the file's order.
  std::stable_sort(spec.axes.begin(), spec.axes.end(), [](const SweepAxis& a, const SweepAxis& b) {
    return std::tie(a.line, a.column) < std::tie(b.line, b.column);
  });
  for (const auto& a : spec.axes) {
    if (std::count_if(spec.axes.begin(), spec.axes.end(),
                      [&](const SweepAxis& b) { return b.key == a.key; }) > 1)
      throw InputError({path, 0, {}}, "axes." + a.key, "the key is swept twice");
  }
  if (spec.sampling.empty()) {
    if (spec.zip) {
      for (const auto& a : spec.axes)
        if (axis_levels(a) != axis_levels(spec.axes.front()))
          throw InputError({path, 0, {}}, "axes." + a.key,
                           fmt::format("combine = \"zip\" needs axes of one length: {} has {} "
                                       "values, {} has {}",
                                       spec.axes.front().key, axis_levels(spec.axes.front()), a.key,
                                       axis_levels(a)));
    } else {
      double n = 1.0;
      for (const auto& a : spec.axes) n *= static_cast<double>(axis_levels(a));
      if (n > static_cast<double>(kMaxSweepPoints))
        throw InputError({path, 0, {}}, "axes",
                         fmt::format("{:.3g} points: at most {:.0e} in one sweep", n,
                                     static_cast<double>(kMaxSweepPoints)));
    }
  }

  return spec;
}

void check_sweep_first_point(const SweepSpec& spec) {
  try {
    const Scenario first =
        parse_scenario(spec.scenario_text, spec.scenario_file, point_overrides(spec, 0));
    if (spec.study != "powerflow") first.require_dynamic(spec.study);
    if (spec.study == "powerflow" && !first.power_system)
      throw InputError({spec.scenario_file, 0, {}}, "network.matpower",
                       "study = \"powerflow\" needs a scenario with [network] matpower");
    // What [options] names must exist at every point, so it is refused here, not row by row.
    if (!spec.converter.empty() && spec.study != "powerflow")
      (void)first.select_converter(spec.converter, "options.converter");
    if (!spec.fault.empty() && !first.find_fault(spec.fault))
      throw InputError(spec.options_where, "options.fault",
                       fmt::format("the scenario has no fault named \"{}\"", spec.fault));
  } catch (const InputError& e) {
    throw InputError(e.where(), e.key(),
                     e.message() + fmt::format(" (the first point of the sweep {})", spec.file));
  }
}

SweepSpec load_sweep(const std::string& path, const std::vector<std::string>& overrides) {
  SweepSpec spec = parse_sweep(read_input_file(path, "sweep file"), path, overrides);
  // The base scenario, beside the sweep file; its first point must read (a misspelt axis key
  // is refused here, not at every row).
  const fs::path base = fs::path(path).parent_path() / spec.scenario_name;
  spec.scenario_file = base.lexically_normal().string();
  spec.scenario_text = read_input_file(spec.scenario_file, "scenario file");
  check_sweep_first_point(spec);
  return spec;
}

long axis_levels(const SweepAxis& a) {
  return a.values.empty() ? a.num : static_cast<long>(a.values.size());
}

std::string axis_level(const SweepAxis& a, long k) {
  if (!a.values.empty()) return a.values[static_cast<std::size_t>(k)];
  // Level k of n: from + k·(to − from)/(n − 1), exact at both ends (and, for round steps,
  // between), or from·(to/from)^(k/(n − 1)).
  if (k == 0) return number_text(a.from);
  if (k == a.num - 1) return number_text(a.to);
  const double kk = static_cast<double>(k), nn = static_cast<double>(a.num - 1);
  return number_text(a.log_scale ? a.from * std::pow(a.to / a.from, kk / nn)
                                 : a.from + (a.to - a.from) * kk / nn);
}

long sweep_size(const SweepSpec& spec) {
  if (!spec.sampling.empty()) return spec.samples;
  if (spec.zip) return axis_levels(spec.axes.front());
  long n = 1;
  for (const auto& a : spec.axes) n *= axis_levels(a);
  return n;
}

std::vector<std::string> sweep_point_values(const SweepSpec& spec, long index) {
  std::vector<std::string> out(spec.axes.size());
  if (!spec.sampling.empty()) {
    for (std::size_t a = 0; a < spec.axes.size(); ++a) {
      const double jitter = unit(spec.seed, a, static_cast<std::uint64_t>(index));
      const double u =
          spec.sampling == "lhs"
              ? (static_cast<double>(lhs_stratum(spec.seed, a, static_cast<std::uint64_t>(index),
                                                 static_cast<std::uint64_t>(spec.samples))) +
                 jitter) /
                    static_cast<double>(spec.samples)
              : jitter;
      out[a] = number_text(from_unit(spec.axes[a], u));
    }
    return out;
  }
  if (spec.zip) {
    for (std::size_t a = 0; a < spec.axes.size(); ++a) out[a] = axis_level(spec.axes[a], index);
    return out;
  }
  long rest = index;
  for (std::size_t a = spec.axes.size(); a-- > 0;) {
    const long n = axis_levels(spec.axes[a]);
    out[a] = axis_level(spec.axes[a], rest % n);
    rest /= n;
  }
  return out;
}

std::vector<bool> sweep_numeric_columns(const SweepSpec& spec) {
  std::vector<bool> out = {true};
  for (const auto& a : spec.axes) {
    bool number = a.values.empty();  // a sampled axis
    if (!number) {
      number = true;
      for (const auto& v : a.values) {
        char* end = nullptr;
        std::strtod(v.c_str(), &end);
        number = number && !v.empty() && *end == '\0';
      }
    }
    out.push_back(number);
  }
  for (const auto& r : result_columns(spec))
    out.push_back(r != "synchronism" && r != "fault_class" && r != "tendency" && r != "stable");
  out.insert(out.end(), {false, false, true});
  return out;
}

std::vector<std::string> sweep_columns(const SweepSpec& spec) {
  std::vector<std::string> c = {"point"};
  for (const auto& a : spec.axes) c.push_back(a.key);
  for (const auto& r : result_columns(spec)) c.push_back(r);
  c.insert(c.end(), {"status", "message", "run_time_s"});
  return c;
}

SweepRow run_sweep_point(const SweepSpec& spec, long index) {
  SweepRow row;
  row.index = index;
  row.fields.push_back(fmt::format("{}", index));
  for (const auto& v : sweep_point_values(spec, index)) row.fields.push_back(shown(v));
  const std::size_t n_results = result_columns(spec).size();
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::string> results;
  std::string message;
  try {
    const Scenario s =
        parse_scenario(spec.scenario_text, spec.scenario_file, point_overrides(spec, index));
    bool lost = false;
    results = run_study(spec, s, lost);
    row.status = lost ? "lost" : "ok";
  } catch (const InputError& e) {
    row.status = "input_error";
    message = e.what();
  } catch (const NumericalError& e) {
    row.status = "numerical_error";
    message = e.what();
  } catch (const std::exception& e) {
    row.status = "internal_error";
    message = e.what();
  }
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  results.resize(n_results);
  row.fields.insert(row.fields.end(), results.begin(), results.end());
  row.fields.push_back(row.status);
  row.fields.push_back(printable(message, 2000));
  row.fields.push_back(fmt::format("{:.6f}", dt));
  return row;
}

std::string encode_sweep_row(const SweepRow& row) {
  std::string out = fmt::format("{}\x1f{}", row.index, row.status);
  for (const auto& f : row.fields) {
    out.push_back('\x1f');
    out += f;
  }
  return out;
}

SweepRow decode_sweep_row(const std::string& text) {
  std::vector<std::string> parts(1);
  for (char c : text) {
    if (c == '\x1f')
      parts.emplace_back();
    else
      parts.back().push_back(c);
  }
  IBRSIM_CHECK(parts.size() >= 2, "a sweep row from another process without its status");
  SweepRow row;
  row.index = std::stol(parts[0]);
  row.status = parts[1];
  row.fields.assign(parts.begin() + 2, parts.end());
  return row;
}

nlohmann::json sweep_fingerprint(const SweepSpec& spec) {
  // FNV-1a (64 bits) of the scenario's text: a change of the base scenario is a change of the
  // sweep (a comment too: the table cannot tell which edits matter).
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const char c : spec.scenario_text) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ull;
  }
  nlohmann::json axes = nlohmann::json::array();
  for (const auto& a : spec.axes) {
    nlohmann::json j = {{"key", a.key}};
    if (!a.values.empty()) {
      j["values"] = a.values;
    } else {
      j["from"] = number_text(a.from);
      j["to"] = number_text(a.to);
      if (spec.sampling.empty()) j["num"] = a.num;
      j["scale"] = a.log_scale ? "log" : "linear";
    }
    axes.push_back(std::move(j));
  }
  // The options the study reads.
  nlohmann::json options = nlohmann::json::object();
  const std::string& st = spec.study;
  if (st == "simulate" || st == "cct") options["engine"] = spec.engine;
  if (st != "powerflow") options["converter"] = spec.converter;
  if (st == "cct" || st == "analyze" || st == "smallsignal") options["fault"] = spec.fault;
  if (st == "smallsignal") options["at"] = spec.smallsignal_at;
  if (st == "cct") {
    options["criterion"] = spec.cct.criterion;
    options["tol_s"] = number_text(spec.cct.tol_s);
    options["max_s"] = number_text(spec.cct.max_s);
    options["probes"] = spec.cct.probes;
  }
  if (st == "domain") {
    options["method"] = spec.domain_method;
    if (spec.domain_method != "reverse") options["grid_points"] = spec.domain_grid_points;
  }
  nlohmann::json sampling = nullptr;
  if (!spec.sampling.empty())
    sampling = {{"method", spec.sampling}, {"points", spec.samples}, {"seed", spec.seed}};
  return {{"study", spec.study},          {"scenario_fnv1a64", fmt::format("{:016x}", h)},
          {"set", spec.fixed_overrides},  {"combine", spec.zip ? "zip" : "product"},
          {"axes", std::move(axes)},      {"sampling", std::move(sampling)},
          {"options", std::move(options)}};
}

std::vector<std::string> fingerprint_differences(const nlohmann::json& table,
                                                 const nlohmann::json& now) {
  std::vector<std::string> out;
  if (!table.is_object()) return {"the fingerprint (not a JSON object)"};
  auto text = [](const nlohmann::json* j) {
    return j ? printable(j->dump(), 300) : std::string("none");
  };
  std::vector<std::string> keys;
  for (const auto& [k, v] : now.items()) keys.push_back(k);
  for (const auto& [k, v] : table.items())
    if (!now.contains(k)) keys.push_back(k);
  for (const auto& k : keys) {
    const nlohmann::json* a = table.contains(k) ? &table.at(k) : nullptr;
    const nlohmann::json* b = now.contains(k) ? &now.at(k) : nullptr;
    if (a && b && *a == *b) continue;
    if (k == "scenario_fnv1a64")
      out.push_back("the base scenario (its text changed since the table was written)");
    else if (k == "set")
      out.push_back(fmt::format("the fixed overrides, `set` and --set (the table's: {}; now: {})",
                                text(a), text(b)));
    else
      out.push_back(
          fmt::format("{} (the table's: {}; now: {})", printable(k, 100), text(a), text(b)));
  }
  return out;
}

namespace {

bool is_number_text(const std::string& s) {
  if (s.empty() || std::isspace(static_cast<unsigned char>(s.front()))) return false;
  char* end = nullptr;
  std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size();
}

const std::vector<std::string> kRowStatuses = {"ok", "lost", "input_error", "numerical_error",
                                               "internal_error"};

// The fingerprint of the sweep whose table DIR holds, from DIR/sweep.json; null when there is
// none (no sweep.json, not JSON, or written before the fingerprint existed).
nlohmann::json stored_fingerprint(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return nullptr;
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains("fingerprint")) return nullptr;
  return j["fingerprint"];
}

}  // namespace

SweepSummary run_sweep(const SweepSpec& spec, const std::string& out_dir,
                       const SweepOptions& options) {
  if (options.threads < 0 || options.threads > kMaxSweepThreads)
    throw InputError({}, "threads",
                     fmt::format("expected a thread count from 0 (every core) to {}, got {}",
                                 kMaxSweepThreads, options.threads));
  SweepSummary sum;
  sum.points = sweep_size(spec);
  const std::vector<std::string> columns = sweep_columns(spec);
  const std::vector<bool> numeric = sweep_numeric_columns(spec);
  const std::string header = join_csv(columns);
  const nlohmann::json fingerprint = sweep_fingerprint(spec);
  OutputFolder folder(out_dir, {"results.csv", "results.h5", "sweep.json"}, options.resume);
  const std::string table = folder.path("results.csv");
  const std::string sweep_json = folder.path("sweep.json");
  const auto again = [] { return "; remove the table or use another --out"; };

  // --resume: keep the complete rows of this sweep, in point order, and drop a torn last line.
  // The table must be this sweep's (sweep.json's fingerprint) and every kept row one this sweep
  // writes: its point's axis values, a documented status, numbers in the number columns.
  long start = 0;
  std::uintmax_t keep_bytes = 0;
  bool have_table = false;
  if (options.resume) {
    std::ifstream in(table, std::ios::binary);
    if (in) {
      have_table = true;
      const nlohmann::json stored = stored_fingerprint(sweep_json);
      if (!stored.is_null()) {
        const auto diff = fingerprint_differences(stored, fingerprint);
        if (!diff.empty()) {
          std::string what;
          for (const auto& d : diff) what += (what.empty() ? "" : "; ") + d;
          throw InputError({sweep_json, 0, {}}, "",
                           fmt::format("--resume: {} holds the rows of another sweep: {}{}", table,
                                       what, again()));
        }
      }
      const std::size_t status_col = columns.size() - 3;
      std::string line;
      std::uintmax_t offset = 0;
      bool first = true;
      while (std::getline(in, line)) {
        if (in.eof()) break;  // no line break: torn by an interruption
        offset += line.size() + 1;
        if (first) {
          if (line != header)
            throw InputError({table, 1, {}}, "",
                             "--resume: the table holds another sweep's columns; remove it or "
                             "use another --out");
          first = false;
          keep_bytes = offset;
          continue;
        }
        const InputLocation here{
            table,
            static_cast<int>(std::min<long>(start + 2, std::numeric_limits<int>::max())),
            {}};
        const auto f = csv_fields(line);
        std::vector<std::string> expect = {fmt::format("{}", start)};
        if (start < sum.points)
          for (const auto& v : sweep_point_values(spec, start)) expect.push_back(shown(v));
        if (start >= sum.points || f.size() != columns.size() ||
            !std::equal(expect.begin(), expect.end(), f.begin()))
          throw InputError(here, "",
                           fmt::format("--resume: row {} is not point {} of this sweep (its "
                                       "axes changed?){}",
                                       start + 2, start, again()));
        if (std::find(kRowStatuses.begin(), kRowStatuses.end(), f[status_col]) ==
            kRowStatuses.end())
          throw InputError(here, "status",
                           fmt::format("--resume: the row of point {} has the status \"{}\", not "
                                       "one of ok, lost, input_error, numerical_error, "
                                       "internal_error{}",
                                       start, printable(f[status_col], 100), again()));
        for (std::size_t k = 0; k < f.size(); ++k)
          if (numeric[k] && !f[k].empty() && !is_number_text(f[k]))
            throw InputError(here, columns[k],
                             fmt::format("--resume: the row of point {} holds \"{}\" in a number "
                                         "column{}",
                                         start, printable(f[k], 100), again()));
        ++start;
        keep_bytes = offset;
      }
      if (first) have_table = false;  // empty or torn header
      if (start > 0 && stored.is_null())
        throw InputError({sweep_json, 0, {}}, "",
                         fmt::format("--resume: {} does not say which sweep the rows of {} belong "
                                     "to (missing, unreadable, or written by an older ibrsim "
                                     "without a fingerprint){}",
                                     sweep_json, table, again()));
    }
    sum.resumed = start;
  }
  std::FILE* f = nullptr;
  if (have_table) {
    std::error_code ec;
    fs::resize_file(table, keep_bytes, ec);
    if (ec) throw OutputError(table, "cannot truncate the torn last row: " + ec.message());
    f = std::fopen(table.c_str(), "ab");
  } else {
    f = std::fopen(table.c_str(), "wb");
  }
  if (!f) throw OutputError(table, std::string("cannot open for writing: ") + std::strerror(errno));
  // Closed on every way out (an exception before the checked close below).
  struct Closer {
    std::FILE*& f;
    ~Closer() {
      if (f) std::fclose(f);
    }
  } closer{f};
  auto write_line = [&](const std::string& line) {
    const bool ok = std::fwrite(line.data(), 1, line.size(), f) == line.size() &&
                    std::fputc('\n', f) != EOF && std::fflush(f) == 0;
    if (!ok) {
      const std::string why = std::strerror(errno);
      std::fclose(f);
      f = nullptr;
      throw OutputError(table, "writing failed: " + why);
    }
  };
  if (!have_table) write_line(header);
  folder.adopt("results.csv");
  // sweep.json names the sweep from the start, so that a table left by an interruption or a
  // crash can be resumed (and one of another sweep refused).
  const auto summary_json = [&](bool complete, long rows, bool h5) {
    nlohmann::json j = {{"hdf5", h5 ? nlohmann::json("results.h5") : nlohmann::json(nullptr)},
                        {"sweep", spec.file},
                        {"scenario", spec.scenario_file},
                        {"study", spec.study},
                        {"points", sum.points},
                        {"rows", rows},
                        {"complete", complete},
                        {"columns", columns},
                        {"fingerprint", fingerprint}};
    return j.dump(2) + "\n";
  };
  write_file_atomically(sweep_json, summary_json(false, start, false));

  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  int threads = options.threads > 0 ? options.threads : static_cast<int>(hw);
  threads = static_cast<int>(std::min<long>(threads, std::max<long>(1, sum.points - start)));
  SweepRemote* remote = options.remote;
  sum.remote_workers = remote ? remote->workers() : 0;

  // Workers take the next point (a work queue: CCT points differ tenfold in cost) within a
  // window ahead of the first row not yet written, so that rows wait in memory only there.
  const long window = 16L * (threads + sum.remote_workers);
  std::mutex m;
  std::condition_variable cv_work, cv_done;
  long next = start, written = start;
  std::map<long, SweepRow> done;
  bool stopping = false, polled_stop = false;
  std::exception_ptr failure;
  auto stop_requested = [&] {
    return stopping || polled_stop || (options.stop && options.stop->load());
  };
  auto worker = [&] {
    for (;;) {
      long i;
      {
        std::unique_lock<std::mutex> lock(m);
        cv_work.wait(lock, [&] {
          return stop_requested() || next >= sum.points || next < written + window;
        });
        if (stop_requested() || next >= sum.points) return;
        i = next++;
      }
      SweepRow row = run_sweep_point(spec, i);
      {
        std::lock_guard<std::mutex> lock(m);
        done.emplace(i, std::move(row));
      }
      cv_done.notify_one();
    }
  };
  // A thread the system refuses (RLIMIT_NPROC, threads-max) throws std::system_error: the sweep
  // runs on the threads it obtained, and with none the writer computes the points itself.
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(threads));
  for (int k = 0; k < threads; ++k) {
    try {
      pool.emplace_back(worker);
    } catch (const std::system_error& e) {
      sum.thread_note = fmt::format(
          "the system refused to start thread {} of {} ({}): the sweep runs on {}", k + 1, threads,
          e.code().message(), k == 0 ? std::string("the calling thread") : fmt::format("{}", k));
      break;
    }
  }
  sum.threads = std::max(1, static_cast<int>(pool.size()));
  try {
    std::unique_lock<std::mutex> lock(m);
    // The remote workers' share of the queue (called with the lock held).
    const std::function<long()> take = [&]() -> long {
      if (stop_requested() || next >= sum.points) return -2;
      if (next >= written + window) return -1;
      return next++;
    };
    std::vector<SweepRow> arrived;
    auto last_poll = std::chrono::steady_clock::now();
    while (written < sum.points) {
      if (remote) {
        remote->poll(take, arrived);
        for (auto& row : arrived) done.emplace(row.index, std::move(row));
        arrived.clear();
      }
      if (pool.empty() && !stop_requested() && next < sum.points && next < written + window) {
        const long i = next++;  // no worker thread: this one computes
        lock.unlock();
        SweepRow row = run_sweep_point(spec, i);
        lock.lock();
        done.emplace(i, std::move(row));
      } else {
        // Remote workers are polled every millisecond; local ones notify.
        cv_done.wait_for(lock, std::chrono::milliseconds(remote ? 1 : 100), [&] {
          return done.count(written) > 0 || (stop_requested() && written == next);
        });
      }
      while (done.count(written)) {
        SweepRow row = std::move(done[written]);
        done.erase(written);
        ++written;
        lock.unlock();
        write_line(join_csv(row.fields));
        ++sum.computed;
        if (row.status == "lost") ++sum.lost;
        if (row.status != "ok" && row.status != "lost") ++sum.failed;
        if (options.progress) options.progress(written, sum.points);
        cv_work.notify_all();
        lock.lock();
      }
      if (options.poll && !polled_stop &&
          std::chrono::steady_clock::now() - last_poll >= std::chrono::milliseconds(50)) {
        lock.unlock();
        const bool stop = options.poll();
        lock.lock();
        last_poll = std::chrono::steady_clock::now();
        if (stop) {
          polled_stop = true;
          cv_work.notify_all();
        }
      }
      if (stop_requested() && written == next) break;  // the running points are written
    }
    if (written < sum.points) sum.interrupted = true;
  } catch (...) {
    failure = std::current_exception();
  }
  {
    std::lock_guard<std::mutex> lock(m);
    stopping = true;
  }
  cv_work.notify_all();
  for (auto& t : pool) t.join();
  if (remote) {
    try {
      remote->finish();
    } catch (...) {
      if (!failure) failure = std::current_exception();
    }
  }
  if (f) {
    const bool closed = std::fclose(f) == 0;
    f = nullptr;
    if (!closed && !failure)
      failure = std::make_exception_ptr(
          OutputError(table, std::string("closing failed: ") + std::strerror(errno)));
  }
  if (failure) std::rethrow_exception(failure);
  sum.written = written;
  // The columnar copy of a complete table (rebuilt from the CSV, which stays the record).
  const bool h5 = !sum.interrupted && hdf5_available();
  std::error_code ec;
  fs::remove(folder.path("results.h5"), ec);
  if (h5) {
    csv_to_hdf5(table, folder.path("results.h5"), numeric);
    folder.adopt("results.h5");
  }
  folder.write("sweep.json", summary_json(!sum.interrupted, sum.written, h5));
  folder.commit();
  if (options.table_ready) options.table_ready(table);
  return sum;
}

}  // namespace ibrsim
