#include "studies/cct.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <thread>

#include <fmt/format.h>

#include "analysis/grid_codes.h"
#include "core/error.h"
#include "core/work_pool.h"
#include "sim/device_set.h"
#include "sim/outputs.h"
#include "sim/power_flow_init.h"
#include "studies/simulate.h"

namespace ibrsim {

namespace {

const LvrtCurve* curve_of(const std::string& criterion, OptionNaming naming = OptionNaming::kCli) {
  if (criterion == "synchronism") return nullptr;
  const std::string prefix = "lvrt-curve:";
  if (criterion.rfind(prefix, 0) != 0)
    throw InputError({}, option_name(naming, "criterion"),
                     fmt::format("unknown criterion \"{}\"; expected synchronism or "
                                 "lvrt-curve:NAME (NAME one of {})",
                                 criterion, fmt::join(lvrt_curve_names(), ", ")));
  return &lvrt_curve(criterion.substr(prefix.size()));
}

std::size_t fault_index(const Scenario& s, const std::string& name) {
  if (s.faults.empty())
    throw InputError({s.file, 0, {}}, "fault", "the scenario has no [fault.NAME] table");
  if (name.empty()) return 0;
  for (std::size_t i = 0; i < s.faults.size(); ++i)
    if (s.faults[i].name == name) return i;
  throw InputError({}, "--fault", fmt::format("no fault named \"{}\"", name));
}

}  // namespace

bool cct_probe(const Scenario& base, const CctOptions& opt, double d) {
  const LvrtCurve* curve = curve_of(opt.criterion);
  Scenario s = base;
  FaultParams& f = s.faults[fault_index(s, opt.fault)];
  f.duration_s = d;
  // Long enough to see the outcome: a second after clearing, and the whole LVRT curve.
  s.simulation.t_end_s = std::max({s.simulation.t_end_s, f.clearing_s() + 1.0,
                                   curve ? f.start_s + curve->last_time_s() + 0.1 : 0.0});
  // Stop a probe as soon as its outcome is known: a pole slip after clearing (SPEC.md §6), or the
  // voltage below the curve. An ideal converter spinning after a slip can also defeat the solver,
  // which must not count as a numerical failure of the bisection.
  // The converters judged: the chosen one, or every converter.
  const DeviceSet devices = make_devices(s);
  const OutputLayout layout(s, devices, opt.converter);
  std::vector<std::pair<std::size_t, std::size_t>> judged;  // (delta_deg, u_pu) columns
  auto column = [&](const std::string& name) {
    const auto& c = layout.columns();
    return static_cast<std::size_t>(std::find(c.begin(), c.end(), name) - c.begin());
  };
  for (const auto& c : s.converters)
    if (opt.converter.empty() || c.name == opt.converter)
      judged.emplace_back(column(c.name + ".delta_deg"), column(c.name + ".u_pu"));
  // Angles against the run's reference, as the summary judges them (sim/outputs.h); a machine
  // slips when its own angle against it swings by 180°.
  const AngleReference reference(s, layout.columns());
  const std::vector<std::size_t>& mcol = reference.machine_columns();
  std::vector<double> d0(judged.size(), std::numeric_limits<double>::quiet_NaN());
  std::vector<double> m0(mcol.size(), std::numeric_limits<double>::quiet_NaN());
  bool failed = false;
  const double clearing = f.clearing_s(), start = f.start_s;
  auto stop_when = [&](const std::vector<double>& row) {
    const double t = row[0];
    const double ref = reference(row);
    for (std::size_t k = 0; k < mcol.size(); ++k) {
      const double rel = row[mcol[k]] - ref;
      if (std::isnan(m0[k])) m0[k] = rel;
      if (std::fabs(rel - m0[k]) > 180.0) failed = true;
    }
    for (std::size_t j = 0; j < judged.size(); ++j) {
      const double delta = row[judged[j].first] - ref, u = row[judged[j].second];
      if (std::isnan(d0[j])) d0[j] = delta;
      if (t > clearing && std::fabs(delta - d0[j]) >= 180.0) failed = true;
      // The recovery must meet the curve (Section V-C): from clearing on, U_c(t) stays above
      // the curve of the time since the fault started. During the fault the voltage is the
      // fault's.
      if (curve && t > clearing && u < curve->voltage_at(t - start)) failed = true;
    }
    return failed;
  };
  SimulateOptions so;
  so.engine = opt.engine;
  so.converter = opt.converter;
  so.stop_when = stop_when;
  const SimulationResult r = simulate(s, so);
  if (failed) return false;
  // A machine's pole slip at a row the check above did not see (the summary's event rows).
  if (r.summary.value("machines_synchronism", "kept") != "kept") return false;
  for (const auto& c : s.converters)
    if ((opt.converter.empty() || c.name == opt.converter) &&
        r.summary["converters"][c.name]["faults"][f.name]["synchronism"] != "kept")
      return false;
  return true;
}

void check_cct_options(const CctOptions& opt) {
  curve_of(opt.criterion, opt.naming);
  check_engine_name(opt.engine, option_name(opt.naming, "engine"));
  const std::string tol = option_name(opt.naming, "tol-s"), max = option_name(opt.naming, "max-s");
  if (!(opt.tol_s >= 1e-6 && opt.tol_s <= 100.0))
    throw InputError({}, tol,
                     fmt::format("expected a tolerance of 1e-6 to 100 s, got {}", opt.tol_s));
  if (!(opt.max_s <= 100.0))
    throw InputError({}, max, fmt::format("expected at most 100 s, got {}", opt.max_s));
  if (!(opt.max_s > opt.tol_s))
    throw InputError({}, max, fmt::format("expected {} larger than {}", max, tol));
  if (!(opt.probes >= 1 && opt.probes <= 64))
    throw InputError({}, option_name(opt.naming, "probes"),
                     fmt::format("expected 1 to 64 probes per round, got {}", opt.probes));
}

CctResult critical_clearing_time(const Scenario& scenario, const CctOptions& opt) {
  std::optional<Scenario> initialized;
  const Scenario& s = dynamic_scenario(scenario, initialized, "cct");
  check_cct_options(opt);  // before any run
  const std::size_t fi = fault_index(s, opt.fault);
  CctResult r;
  r.criterion = opt.criterion;
  r.engine = opt.engine;
  r.probes = opt.probes;
  // Without converters the CCT is the machines' (pole slips; no LVRT strategy: ""); without
  // either there is nothing that can lose synchronism.
  if (s.converters.empty() && opt.converter.empty()) {
    if (s.machines.empty() || opt.criterion != "synchronism")
      s.select_converter(opt.converter, option_name(opt.naming, "converter"));  // the refusal
  } else {
    r.strategy = to_string(s.select_converter(opt.converter).lvrt.strategy);
  }
  const int rounds_estimate =
      1 + static_cast<int>(std::ceil(std::log(opt.max_s / opt.tol_s) / std::log(opt.probes + 1.0)));
  auto report = [&] {
    if (opt.progress)
      opt.progress(r.simulations, std::max(r.simulations, 2 + opt.probes * rounds_estimate));
  };
  // A probe whose model has no solution (an ideal converter losing its algebraic root: the
  // paper's "no solution, leading to a loss of synchronization") fails the criterion, and is
  // reported. Any other numerical failure (a diverged state, a solver that cannot proceed) ends
  // the study: it is never counted as stable or unstable.
  std::mutex failures_mutex;
  auto probe = [&](double d) {
    try {
      return cct_probe(s, opt, d);
    } catch (const NumericalError& e) {
      if (e.kind() != NumericalError::Kind::kNoSolution)
        throw NumericalError(
            e.time_s(), e.state(),
            fmt::format("the CCT probe with a {:.6f} s fault failed: {}", d, e.what()), e.kind());
      std::lock_guard<std::mutex> lock(failures_mutex);
      r.failed_runs.push_back(fmt::format("duration {:.6f} s: {}", d, e.what()));
      return false;
    }
  };
  // The probes of a round run on the pool (core/work_pool.h); which durations are probed
  // depends on opt.probes only, never on the thread count, so the result does not either.
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  WorkPool pool(std::min(opt.threads > 0 ? opt.threads : hw, opt.probes));
  auto run_all = [&](const std::vector<double>& durations) {
    std::vector<char> pass(durations.size(), 0);
    pool.run(static_cast<long>(durations.size()), [&](long k) {
      pass[static_cast<std::size_t>(k)] = probe(durations[static_cast<std::size_t>(k)]);
    });
    r.simulations += static_cast<int>(durations.size());
    report();
    // Failures in the order of the durations, whatever order the threads finished in.
    std::sort(r.failed_runs.begin(), r.failed_runs.end());
    return pass;
  };
  (void)fi;
  double lo = opt.tol_s, hi = opt.max_s;
  const auto ends = run_all({lo, hi});
  const bool lo_ok = ends[0] != 0, hi_ok = ends[1] != 0;
  if (!lo_ok) {
    r.lo_s = 0.0;
    r.hi_s = lo;
    r.message = fmt::format("no stable duration: even a {:.6g} s fault fails the criterion", lo);
    if (!r.failed_runs.empty() &&
        r.failed_runs.front().find(fmt::format("{:.6f}", lo)) != std::string::npos)
      throw NumericalError(-1.0, r.failed_runs.front(),
                           "the shortest CCT probe failed numerically: the scenario cannot be "
                           "simulated");
    return r;
  }
  if (hi_ok) {
    r.lo_s = hi;
    r.hi_s = hi;
    r.message = fmt::format("no unstable duration below --max-s = {:.6g} s", hi);
    return r;
  }
  // (probes + 1)-section: `probes` interior durations per round, evenly spaced; the criterion is
  // assumed monotone in the duration, so the bracket becomes the interval around the first
  // failing probe. Two probes per round is the trisection of earlier versions.
  while (hi - lo > opt.tol_s) {
    std::vector<double> d(static_cast<std::size_t>(opt.probes));
    for (int k = 0; k < opt.probes; ++k)
      d[static_cast<std::size_t>(k)] = lo + (hi - lo) * (k + 1) / (opt.probes + 1);
    const auto pass = run_all(d);
    double new_lo = lo, new_hi = hi;
    for (std::size_t k = 0; k < d.size(); ++k) {
      if (!pass[k]) {
        new_hi = d[k];
        break;
      }
      new_lo = d[k];
    }
    lo = new_lo;
    hi = new_hi;
  }
  r.lo_s = lo;
  r.hi_s = hi;
  r.cct_s = lo;
  return r;
}

}  // namespace ibrsim
