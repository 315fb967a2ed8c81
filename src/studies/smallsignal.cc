#include "studies/smallsignal.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <memory>

#include <fmt/format.h>

#include "core/complex.h"
#include "core/error.h"
#include "rms/network_rows.h"
#include "rms/rms_engine.h"
#include "rms/rms_model.h"
#include "rms/rms_setup.h"
#include "sim/device_set.h"
#include "sim/ports.h"
#include "sim/power_flow_init.h"
#include "sim/steady_state.h"

namespace ibrsim {

namespace {

// ---- The model ------------------------------------------------------------------------------

// The RMS engine's model of a scenario (in the engine's network formulation, rms/rms_setup.h),
// with what it points into. Not movable: the model keeps pointers to the devices and the
// network.
struct RmsSystem {
  DeviceSet devices;
  RmsNetwork net;
  RmsModel model;
  std::unique_ptr<JacobianPiece> jacobian;  // the buses' formulation: make_consistent's sparse step
  explicit RmsSystem(const Scenario& s)
      : devices(make_devices(s)),
        net(set_up_rms_network(s, devices)),
        model(s, devices, *net.rows, net.ss.v_node, net.negative.get()),
        jacobian(make_jacobian_piece(model, net, s.simulation.rtol, s.simulation.atol)) {}
  RmsSystem(const RmsSystem&) = delete;
  RmsSystem& operator=(const RmsSystem&) = delete;
};

// The one place this study constructs the RMS engine's model (the engine's own constructor
// sequence, rms_engine.cc): when RmsModel's constructor changes, this changes with it.
std::unique_ptr<RmsSystem> make_rms_system(const Scenario& s) {
  return std::make_unique<RmsSystem>(s);
}

// Every variable's name: the node voltages by bus, the devices' by device and variable.
std::vector<std::string> variable_names(const Scenario& s, const RmsModel& m) {
  std::vector<std::string> names(static_cast<std::size_t>(m.size()));
  const NetworkRows& net = m.network();
  for (std::size_t p = 0; p < net.nodes(); ++p) {
    const std::string bus = s.network.buses[net.bus_of_node(p)].name;
    names[2 * p] = "bus " + bus + ".v_re";
    names[2 * p + 1] = "bus " + bus + ".v_im";
  }
  const auto& all = m.devices().all;
  // The negative-sequence sources' bus voltages (rms/negative_sequence_rows.h).
  if (const NegativeSequenceRows* neg = m.negative_sequence())
    for (std::size_t j = 0; j < neg->size(); ++j) {
      const std::string bus = s.network.buses[all[neg->sources()[j]]->bus()].name;
      names[2 * (net.nodes() + j)] = "bus " + bus + ".v2_re";
      names[2 * (net.nodes() + j) + 1] = "bus " + bus + ".v2_im";
    }
  for (std::size_t i = 0; i < all.size(); ++i) {
    const auto& vars = all[i]->rms_variables();
    for (std::size_t k = 0; k < vars.size(); ++k)
      names[static_cast<std::size_t>(m.device_offset(i)) + k] = all[i]->name() + "." + vars[k].name;
  }
  return names;
}

DaeView dae_view(const RmsModel& m, double t, const std::vector<std::string>& names) {
  DaeView d;
  d.n = m.size();
  d.differential = m.differential();
  d.residual = [&m, t](const double* y, const double* yp, double* r) {
    return m.residual(t, y, yp, r);
  };
  d.describe = [&m](const double* y) { return m.describe(y); };
  d.names = names;
  d.time_s = t;
  return d;
}

double max_abs(const std::vector<double>& v) {
  double m = 0.0;
  for (double x : v) m = std::max(m, std::fabs(x));
  return m;
}

// ---- The frozen state of a simulation --------------------------------------------------------

// Integrates the model from the consistent state (y, y') at t0 to t_stop by variable-step BDF2
// (backward Euler after each restart) with a Newton corrector, applying the faults at their
// instants and settling the devices' modes whenever a guard changes sign (the level checks of the
// devices' logic act on the state as the engine's located events do, to within one step). The
// events at t_stop itself are applied: the state just after them.
void integrate(const Scenario& s, RmsModel& m, double t0, double t_stop,
               const std::vector<TimeEvent>& tev, std::vector<double>& y, std::vector<double>& yp,
               std::vector<std::string>& log) {
  const int n = m.size();
  const auto& diff = m.differential();
  std::size_t next = 0;
  while (next < tev.size() && tev[next].t < t0 - kEventMergeS) ++next;
  double t = t0;
  const double h_nominal = std::min(s.simulation.max_step_s, std::max(1e-4, (t_stop - t0) / 2e4));
  std::vector<double> y_prev = y, g_prev(static_cast<std::size_t>(std::max(1, m.num_roots())));
  std::vector<double> g_now = g_prev;
  m.roots(t, y.data(), g_prev.data());
  double h_prev = 0.0;
  bool restart = true;
  Eigen::MatrixXd jac;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  double jac_c0 = -1.0;
  std::vector<double> r(static_cast<std::size_t>(n)), rb(static_cast<std::size_t>(n));
  std::vector<double> ypb(static_cast<std::size_t>(n));
  auto apply_events = [&]() {
    bool any = false, cleared = false;
    while (next < tev.size() && tev[next].t <= t + kEventMergeS) {
      const TimeEvent& e = tev[next++];
      std::vector<bool> active = m.faults(), tripped = m.tripped();
      active[e.fault] = e.apply;
      if (!e.apply && !s.faults[e.fault].trip_branches.empty()) tripped[e.fault] = true;
      m.set_faults(active, tripped);
      log.push_back(
          fmt::format("t = {:.6f} s: {}", t, fault_event_text(s, s.faults[e.fault], e.apply)));
      cleared = cleared || !e.apply;
      any = true;
    }
    if (!any) return;
    m.make_consistent(t, y, yp);
    if (cleared)
      if (const std::string w = m.on_fault_cleared(t); !w.empty())
        log.push_back(fmt::format("t = {:.6f} s: {}", t, w));
    if (const std::string w = m.settle(t, y, yp); !w.empty())
      log.push_back(fmt::format("t = {:.6f} s: {}", t, w));
    m.roots(t, y.data(), g_prev.data());
    restart = true;
  };
  apply_events();
  while (t < t_stop - 1e-12 * std::max(1.0, t_stop)) {
    const double t_next_event = next < tev.size() ? tev[next].t : t_stop;
    const double bound = std::min(t_stop, t_next_event);
    double h = std::min(h_nominal, bound - t);
    if (bound - (t + h) < 1e-3 * h_nominal) h = bound - t;  // no sliver before a stop
    // yp = c0·Y + b: backward Euler, or BDF2 with step ratio ω = h / h_prev. A corrector that
    // does not converge (a kink crossed inside the step) retries with a fresh Jacobian, then
    // with a quarter of the step by backward Euler.
    double c0 = 0.0, t1 = t;
    std::vector<double> b(static_cast<std::size_t>(n), 0.0), Y;
    auto g_of = [&](const std::vector<double>& yy, std::vector<double>& out,
                    std::vector<double>& ypp) {
      for (int k = 0; k < n; ++k) ypp[k] = diff[k] != 0.0 ? c0 * yy[k] + b[k] : 0.0;
      return m.residual(t1, yy.data(), ypp.data(), out.data());
    };
    bool converged = false;
    for (;;) {
      if (restart) {
        c0 = 1.0 / h;
        for (int k = 0; k < n; ++k) b[k] = -y[k] / h;
      } else {
        const double w = h / h_prev;
        c0 = (1.0 + 2.0 * w) / ((1.0 + w) * h);
        for (int k = 0; k < n; ++k) b[k] = (-(1.0 + w) * y[k] + w * w / (1.0 + w) * y_prev[k]) / h;
      }
      t1 = t + h;
      for (int attempt = 0; attempt < 2 && !converged; ++attempt) {
        Y = y;
        for (int k = 0; k < n; ++k) Y[k] += h * yp[k] * diff[k];
        if (attempt > 0 || jac_c0 != c0) {
          if (!g_of(Y, r, ypb)) break;
          jac.resize(n, n);
          std::vector<double> Yb = Y;
          for (int j = 0; j < n; ++j) {
            const double dh = 1e-7 * std::max(1.0, std::fabs(Y[j]));
            Yb[j] = Y[j] + dh;
            if (!g_of(Yb, rb, ypb)) break;
            Yb[j] = Y[j];
            for (int i = 0; i < n; ++i) jac(i, j) = (rb[i] - r[i]) / dh;
          }
          lu.compute(jac);
          jac_c0 = c0;
        }
        for (int it = 0; it < 10; ++it) {
          if (!g_of(Y, r, ypb)) break;
          Eigen::VectorXd rhs(n);
          for (int i = 0; i < n; ++i) rhs(i) = -r[i];
          const Eigen::VectorXd dx = lu.solve(rhs);
          if (!dx.allFinite()) break;
          double worst = 0.0;
          for (int k = 0; k < n; ++k) {
            Y[k] += dx(k);
            worst = std::max(worst, std::fabs(dx(k)) / (1e-9 + 1e-7 * std::fabs(Y[k])));
          }
          if (worst < 1.0) {
            converged = true;
            break;
          }
        }
        if (!converged) jac_c0 = -1.0;  // a fresh Jacobian on the next attempt
      }
      if (converged || h < 1e-9) break;
      h /= 4.0;
      restart = true;
    }
    if (!converged)
      throw NumericalError(t1, m.describe(y.data()),
                           "small-signal analysis: the integration to the frozen state failed "
                           "(the corrector did not converge down to a step of 1e-9 s)",
                           NumericalError::Kind::kSolver);
    y_prev = y;
    h_prev = h;
    y = Y;
    g_of(Y, r, yp);
    t = t1;
    restart = false;
    if (const std::string bad = m.check_states(y.data()); !bad.empty())
      throw NumericalError(t, bad + "; " + m.describe(y.data()),
                           "the RMS solution diverged on the way to the frozen state",
                           NumericalError::Kind::kDiverged);
    if (m.num_roots() > 0) {
      m.roots(t, y.data(), g_now.data());
      bool crossed = false;
      for (int k = 0; k < m.num_roots(); ++k)
        crossed = crossed || (g_prev[k] > 0.0) != (g_now[k] > 0.0);
      if (crossed) {
        std::vector<double> y_before = y;
        if (const std::string w = m.settle(t, y, yp); !w.empty()) {
          log.push_back(fmt::format("t = {:.6f} s: {}", t, w));
          restart = true;
          jac_c0 = -1.0;
        }
        m.roots(t, y.data(), g_now.data());
      }
      g_prev = g_now;
    }
    if (t >= bound - kEventMergeS) {
      t = bound;
      apply_events();
      jac_c0 = -1.0;
    }
  }
  // The derivatives consistent with the final state (also after an event at t_stop).
  m.make_consistent(t_stop, y, yp);
}

// The state of a simulation of the scenario at t_stop (the events at t_stop applied).
void integrate_to(const Scenario& s, RmsModel& m, double t_stop, std::vector<double>& y,
                  std::vector<double>& yp, std::vector<std::string>& log) {
  y = m.initial_y();
  yp.assign(static_cast<std::size_t>(m.size()), 0.0);
  if (const std::string w = m.settle(0.0, y, yp); !w.empty())
    log.push_back(fmt::format("t = 0: {}", w));
  integrate(s, m, 0.0, t_stop, time_events(s), y, yp, log);
}

// ---- Equilibria ------------------------------------------------------------------------------

struct NewtonOutcome {
  bool converged = false;
  double residual = 0.0;
  int worst_row = -1;  // the equation with the largest residual at the end
  int iterations = 0;
};

constexpr double kEquilibriumTol = 1e-10;

// An eigenvalue whose condition number is above this is reported as nearly defective.
constexpr double kDefectiveCondition = 1e3;

// Damped Newton on F(t, y, 0) = 0 over every variable, with a Jacobian by differences.
NewtonOutcome newton_at_rest(const RmsModel& m, double t, std::vector<double>& y) {
  const int n = m.size();
  const std::vector<double> zero(static_cast<std::size_t>(n), 0.0);
  std::vector<double> r(static_cast<std::size_t>(n)), rb(static_cast<std::size_t>(n));
  auto norm_at = [&](const std::vector<double>& yy, std::vector<double>& out) {
    if (!m.residual(t, yy.data(), zero.data(), out.data()))
      return std::numeric_limits<double>::infinity();
    return max_abs(out);
  };
  NewtonOutcome o;
  double f = norm_at(y, r);
  for (; o.iterations < 60 && std::isfinite(f) && f > kEquilibriumTol; ++o.iterations) {
    Eigen::MatrixXd jac(n, n);
    std::vector<double> yb = y;
    for (int j = 0; j < n; ++j) {
      const double h = 1e-7 * std::max(1.0, std::fabs(y[j]));
      yb[j] = y[j] + h;
      const double fb = norm_at(yb, rb);
      yb[j] = y[j];
      if (!std::isfinite(fb)) return o;
      for (int i = 0; i < n; ++i) jac(i, j) = (rb[i] - r[i]) / h;
    }
    Eigen::VectorXd rhs(n);
    for (int i = 0; i < n; ++i) rhs(i) = -r[i];
    const Eigen::VectorXd dx = jac.fullPivLu().solve(rhs);
    if (!dx.allFinite()) break;
    double lambda = 1.0, fn = f;
    std::vector<double> yn;
    for (int ls = 0; ls < 30; ++ls, lambda /= 2.0) {
      yn = y;
      for (int i = 0; i < n; ++i) yn[i] += lambda * dx(i);
      fn = norm_at(yn, rb);
      if (fn < f) break;
    }
    if (!(fn < f)) break;
    y = yn;
    r = rb;
    f = fn;
  }
  o.converged = f <= kEquilibriumTol;
  o.residual = f;
  if (std::isfinite(f)) {
    norm_at(y, r);
    o.worst_row = static_cast<int>(
        std::max_element(r.begin(), r.end(),
                         [](double a, double b) { return std::fabs(a) < std::fabs(b); }) -
        r.begin());
  }
  return o;
}

// The time the search lets pass between rounds, so that every timer of the devices' discrete
// logic (the decoupled law's activation delay, exit and release holds) has run out: the modes a
// lasting operating point ends in.
constexpr double kTimersRunOut_s = 100.0;

// How long the search simulates the topology in force when Newton from the pre-fault point
// fails: a stable equilibrium the trajectory tends to is then near, and where there is none the
// states that still move say why.
constexpr double kProbe_s = 2.0;

// The states moving fastest at (y, y'): "gfl.delta at 12.3 rad/s".
std::string moving_states(const RmsModel& m, const std::vector<double>& yp,
                          const std::vector<std::string>& names) {
  std::vector<std::pair<double, std::size_t>> rates;
  for (std::size_t k = 0; k < yp.size(); ++k)
    if (m.differential()[k] != 0.0) rates.emplace_back(std::fabs(yp[k]), k);
  std::sort(rates.rbegin(), rates.rend());
  std::string out;
  for (std::size_t i = 0; i < rates.size() && i < 3; ++i) {
    if (rates[i].first < 1e-3 * rates.front().first) break;
    std::string unit;
    const auto& all = m.devices().all;
    for (std::size_t d = 0; d < all.size(); ++d) {
      const int off = m.device_offset(d), k = static_cast<int>(rates[i].second);
      if (k >= off && k < off + all[d]->rms_size())
        unit = all[d]->rms_variables()[static_cast<std::size_t>(k - off)].unit;
    }
    out += fmt::format("{}{} at {:.4g} {}/s", out.empty() ? "" : ", ", names[rates[i].second],
                       yp[rates[i].second], unit);
  }
  return out;
}

// The steady state of the topology the model has now, from y (at t0, right after the topology
// changed): the devices' modes made consistent with the state, Newton at rest, again until the
// modes no longer change; if Newton fails, again from the end of a simulation of kProbe_s in
// that topology. Returns "" when found, else why not.
std::string find_equilibrium(const Scenario& s, RmsModel& m, double t0, std::vector<double>& y,
                             std::vector<double>& yp, const std::vector<std::string>& names,
                             std::string& modes_log, double& t_used) {
  double t = t0;
  auto settle = [&]() {
    const std::string w = m.settle(t, y, yp);
    if (!w.empty()) modes_log += (modes_log.empty() ? "" : "; ") + w;
    return w;
  };
  // Newton with the modes kept consistent: "" when at rest in consistent modes.
  auto at_rest = [&](const std::vector<double>& y_from) -> std::string {
    y = y_from;
    for (int pass = 0; pass < 16; ++pass) {
      const NewtonOutcome o = newton_at_rest(m, t, y);
      std::fill(yp.begin(), yp.end(), 0.0);
      t_used = t;
      if (!settle().empty()) {
        // A mode changed where Newton ended (an LVRT entry once the filtered voltage has
        // followed the fault): again in the new modes, from the start if Newton had failed.
        if (!o.converged) y = y_from;
        continue;
      }
      if (!o.converged) {
        std::string where;
        if (o.worst_row >= 0) {
          const auto k = static_cast<std::size_t>(o.worst_row);
          where = fmt::format("; the largest residual is {}'s equation", names[k]);
        }
        return fmt::format(
            "Newton on F(y, y' = 0) = 0 stops after {} iterations at a "
            "residual of {:.3g}{}",
            o.iterations, o.residual, where);
      }
      // At rest in consistent modes: the timers run out, which may change them again.
      t += kTimersRunOut_s;
      t_used = t;
      if (settle().empty() && newton_at_rest(m, t, y).converged) {
        std::fill(yp.begin(), yp.end(), 0.0);
        return "";
      }
    }
    return "the devices' modes keep changing from one steady state to the next (the LVRT logic "
           "has no consistent mode at rest)";
  };
  try {
    settle();
    const std::vector<double> y_start = y, yp_start = yp;
    const std::string direct = at_rest(y_start);
    if (direct.empty()) return "";
    // From where the topology's own dynamics lead.
    std::vector<std::string> log;
    y = y_start;
    yp = yp_start;
    t = t0;
    integrate(s, m, t0, t0 + kProbe_s, {}, y, yp, log);
    for (const auto& l : log) modes_log += (modes_log.empty() ? "" : "; ") + l;
    const std::vector<double> y_probe = y, yp_probe = yp;
    t = t0 + kProbe_s;
    const std::string probed = at_rest(y_probe);
    if (probed.empty()) return "";
    const std::string moving = moving_states(m, yp_probe, names);
    y = y_probe;
    yp = yp_probe;
    return fmt::format(
        "from the pre-fault point: {}; after {} s of a simulation in this "
        "topology the state still moves ({}): {}",
        direct, number_text(kProbe_s), moving.empty() ? "no state moves" : moving, probed);
  } catch (const NumericalError& e) {
    // The model's own equations without a solution (eq. 11) is the answer, not a failure.
    if (e.kind() != NumericalError::Kind::kNoSolution) throw;
    return std::string(
               "the algebraic equations have no solution with the devices' modes "
               "consistent: ") +
           e.what();
  }
}

// ---- The point's description ------------------------------------------------------------------

std::vector<SmallSignalDevice> device_report(const RmsModel& m, double t,
                                             const std::vector<double>& y) {
  std::vector<SmallSignalDevice> out;
  const auto& all = m.devices().all;
  for (std::size_t i = 0; i < all.size(); ++i) {
    const Device& d = *all[i];
    const Complex v = m.device_voltage(i, y.data());
    const double* yd = y.data() + m.device_offset(i);
    SmallSignalDevice r;
    r.name = d.name();
    r.kind = d.kind();
    r.description = d.rms_describe(v, yd);
    std::vector<double> ch(d.channels().size());
    d.rms_outputs(t, v, yd, ch.data());
    for (std::size_t c = 0; c < ch.size(); ++c)
      if (d.channels()[c].discrete) r.modes.emplace_back(d.channels()[c].name, ch[c] != 0.0);
    if (!d.guards().empty()) {
      std::vector<double> g(d.guards().size());
      d.rms_guards(t, v, yd, g.data());
      for (std::size_t k = 0; k < g.size(); ++k)
        if (d.guards()[k].kink && g[k] != 1.0) r.limits.emplace_back(d.guards()[k].name, g[k]);
    }
    out.push_back(std::move(r));
  }
  return out;
}

// "t=0.25" -> 0.25; InputError otherwise.
double parse_time(const std::string& at, const std::string& option, double t_end) {
  const std::string text = at.substr(2);
  double t = 0.0;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), t);
  if (ec != std::errc() || p != text.data() + text.size() || !std::isfinite(t))
    throw InputError({}, option,
                     fmt::format("expected t=SECONDS (a number), got \"{}\"", printable(at)));
  if (t < 0.0 || t > t_end)
    throw InputError({}, option,
                     fmt::format("t = {} s is outside the run: expected a time within [0, {}] s "
                                 "(simulation.t_end_s)",
                                 number_text(t), number_text(t_end)));
  return t;
}

// "-0.5", "-0.5+6.2j", "6.2j", "-0.5-6.2j" -> the shift; InputError otherwise.
std::complex<double> parse_shift(const std::string& text, const std::string& option) {
  auto bad = [&]() {
    return InputError({}, option,
                      fmt::format("expected a shift RE, RE+IMj or IMj (1/s, rad/s), got \"{}\"",
                                  printable(text)));
  };
  const char* p = text.data();
  const char* end = text.data() + text.size();
  double a = 0.0, b = 0.0;
  auto [q, ec] = std::from_chars(p, end, a);
  if (ec != std::errc() || !std::isfinite(a)) throw bad();
  std::complex<double> s;
  if (q == end) {
    s = {a, 0.0};
  } else if (*q == 'j' && q + 1 == end) {
    s = {0.0, a};
  } else if (*q == '+' || *q == '-') {
    const bool minus = *q == '-';
    const char* r = q + 1;
    const auto [e, ec2] = std::from_chars(r, end, b);
    if (ec2 != std::errc() || !std::isfinite(b) || e + 1 != end || *e != 'j' || r == e ||
        *r == '-' || *r == '+')
      throw bad();
    s = {a, minus ? -b : b};
  } else {
    throw bad();
  }
  return s;
}

// The RMS engine's own run to t against the frozen state: the largest difference of the
// devices' continuous channels in the last row (relative to max(1, |value|)).
void engine_check(const Scenario& s, const RmsModel& m, double t, const std::vector<double>& y,
                  SmallSignalResult& out) {
  for (const FaultParams& f : s.faults)
    if (std::fabs(f.start_s - t) < 1e-6 || std::fabs(f.clearing_s() - t) < 1e-6) {
      out.notes.push_back(
          "the frozen state is not compared with the RMS engine's run: an event "
          "falls at that instant");
      return;
    }
  if (t <= 0.0) return;
  Scenario run = s;
  run.simulation.t_end_s = t;
  const SimulationResult res = simulate_rms(run, {});
  const std::vector<double>& last = res.series.rows.back();
  const auto& all = m.devices().all;
  double worst = 0.0;
  std::string which;
  for (std::size_t i = 0; i < all.size(); ++i) {
    const Device& d = *all[i];
    std::vector<double> ch(d.channels().size());
    d.rms_outputs(t, m.device_voltage(i, y.data()), y.data() + m.device_offset(i), ch.data());
    for (std::size_t c = 0; c < ch.size(); ++c) {
      if (d.channels()[c].discrete) continue;
      const std::string col = d.name() + "." + d.channels()[c].name;
      const auto it = std::find(res.series.columns.begin(), res.series.columns.end(), col);
      if (it == res.series.columns.end()) continue;
      const double e = last[static_cast<std::size_t>(it - res.series.columns.begin())];
      const double diff = std::fabs(ch[c] - e) / std::max(1.0, std::fabs(e));
      if (diff >= worst) {
        worst = diff;
        which = col;
      }
    }
  }
  out.engine_check_difference = worst;
  out.engine_check_channel = which;
}

}  // namespace

SmallSignalResult small_signal(const Scenario& scenario, const SmallSignalOptions& o) {
  const std::string at_opt = option_name(o.naming, "at");
  const std::string fault_opt = option_name(o.naming, "fault");
  const std::string modes_opt = option_name(o.naming, "modes");
  if (o.modes < 0 || o.modes > 1000)
    throw InputError({}, modes_opt, fmt::format("expected 0 to 1000 modes, got {}", o.modes));
  const bool at_time = o.at.rfind("t=", 0) == 0;
  if (!at_time && o.at != "pre_fault" && o.at != "on_fault" && o.at != "post_fault")
    throw InputError({}, at_opt,
                     fmt::format("expected pre_fault, on_fault, post_fault or t=SECONDS, got "
                                 "\"{}\"",
                                 printable(o.at)));
  if (scenario.converters.empty() && scenario.motors.empty() && scenario.machines.empty() &&
      !scenario.power_system)
    throw InputError(scenario.where(""), "",
                     "no dynamic state to analyse: the scenario has no converter, motor or "
                     "machine");
  std::optional<Scenario> initialized;
  const Scenario& s = dynamic_scenario(scenario, initialized, "smallsignal");
  SmallSignalResult out;
  out.scenario = s.name;
  out.at = at_time ? "t" : o.at;
  const FaultParams* fault = nullptr;
  std::size_t fault_index = 0;
  if (!at_time && o.at != "pre_fault") {
    if (s.faults.empty())
      throw InputError(
          {}, at_opt, fmt::format("{} needs a fault, and the scenario has no [fault] table", o.at));
    fault = o.fault.empty() ? &s.faults.front() : s.find_fault(o.fault);
    if (!fault) {
      std::vector<std::string> names;
      for (const auto& f : s.faults) names.push_back(f.name);
      throw InputError({}, fault_opt,
                       fmt::format("no fault \"{}\"; the scenario's faults: {}", printable(o.fault),
                                   join(names)));
    }
    fault_index = static_cast<std::size_t>(fault - s.faults.data());
    out.fault = fault->name;
  } else if (!o.fault.empty() && !at_time) {
    throw InputError({}, fault_opt, "a fault is chosen only with on_fault or post_fault");
  }
  const double t_req = at_time ? parse_time(o.at, at_opt, s.simulation.t_end_s) : 0.0;
  const std::string sigma_opt = option_name(o.naming, "sigma");
  std::vector<std::complex<double>> sigma_given;
  if (!o.sigma.empty()) sigma_given.push_back(parse_shift(o.sigma, sigma_opt));
  if (!o.sigma.empty() && o.modes < 1)
    throw InputError({}, modes_opt, "a shift needs at least one mode (--modes K ≥ 1)");

  const std::unique_ptr<RmsSystem> sys = make_rms_system(s);
  RmsModel& m = sys->model;
  const int n = m.size();
  const std::vector<std::string> names = variable_names(s, m);
  out.variables = n;
  if (std::none_of(m.differential().begin(), m.differential().end(),
                   [](double d) { return d != 0.0; }))
    throw InputError(s.where(""), "",
                     "no dynamic state to analyse: every variable of the scenario's devices is "
                     "algebraic");

  std::vector<double> y = m.initial_y(), yp(static_cast<std::size_t>(n), 0.0);
  double t_lin = 0.0;
  std::string modes_log;
  if (at_time) {
    std::vector<std::string> log;
    integrate_to(s, m, t_req, y, yp, log);
    out.t_s = t_req;
    t_lin = t_req;
    for (const auto& l : log) out.notes.push_back("on the way: " + l);
  } else {
    m.settle(0.0, y, yp);
    out.t_s = 0.0;
    if (fault) {
      std::vector<bool> active(s.faults.size(), false), tripped(s.faults.size(), false);
      if (o.at == "on_fault") {
        active[fault_index] = true;
        out.t_s = fault->start_s;
      } else {
        tripped[fault_index] = !fault->trip_branches.empty();
        out.t_s = fault->clearing_s();
      }
      m.set_faults(active, tripped);
      const std::string why = find_equilibrium(s, m, out.t_s, y, yp, names, modes_log, t_lin);
      if (!why.empty()) {
        out.equilibrium = false;
        out.equilibrium_note = fmt::format("no {} equilibrium found: {}",
                                           o.at == "on_fault" ? "on-fault" : "post-fault", why);
        out.devices = device_report(m, t_lin, y);
        if (!modes_log.empty()) out.notes.push_back("modes on the way: " + modes_log);
        return out;
      }
      if (!modes_log.empty()) out.notes.push_back("modes at the point: " + modes_log);
    }
  }
  // The states' rates at the point.
  {
    std::vector<double> r(static_cast<std::size_t>(n));
    m.residual(t_lin, y.data(), yp.data(), r.data());
  }
  double max_rate = 0.0;
  for (int k = 0; k < n; ++k)
    if (m.differential()[k] != 0.0) max_rate = std::max(max_rate, std::fabs(yp[k]));
  out.max_state_derivative = max_rate;
  if (at_time) {
    out.equilibrium = false;
    out.equilibrium_note = fmt::format(
        "the frozen state of a simulation at t = {} s: a linearisation along the trajectory, "
        "not an equilibrium (the largest state derivative there is {:.3g})",
        number_text(t_req), max_rate);
  } else {
    out.equilibrium = max_rate < 1e-6;
    out.equilibrium_note =
        out.equilibrium
            ? (o.at == "pre_fault" ? "the pre-fault steady state (the RMS engine's initial state)"
                                   : fmt::format("the RMS steady state with the {} network",
                                                 o.at == "on_fault" ? "faulted" : "post-fault"))
            : fmt::format("the initial state is not at rest (largest state derivative {:.3g})",
                          max_rate);
  }
  out.devices = device_report(m, t_lin, y);

  // Dense differences of the whole residual on the ports' few variables; grouped (sparse)
  // differences, a sparse LU of g_y and, above dense_max_states states or with a shift,
  // Spectra's shift-and-invert on the buses' formulation (docs/MODEL.md §17).
  DaeView dae = dae_view(m, t_lin, names);
  const int n_states = static_cast<int>(std::count_if(
      m.differential().begin(), m.differential().end(), [](double d) { return d != 0.0; }));
  const bool shifted = !sigma_given.empty() || n_states > o.dense_max_states;
  const bool sparse = shifted || uses_bus_formulation(s);
  Linearisation lin;
  if (sparse) {
    dae.pattern = m.jacobian_pattern();
    const SparseJacobians sj = sparse_jacobians(dae, y, yp);
    out.jacobian = "sparse";
    out.jacobian_groups = sj.groups;
    lin.states = sj.states;
    lin.algebraic = sj.algebraic;
    if (shifted) {
      const int k = std::min(n_states - 2, std::max(1, o.modes));
      if (n_states < 3)
        throw InputError({}, sigma_opt,
                         fmt::format("shift-and-invert needs at least 3 states; the scenario has "
                                     "{}: leave the shift out",
                                     n_states));
      out.eigen_method = "shift_invert";
      if (!sigma_given.empty()) {
        out.shifts = sigma_given;
      } else {
        for (double f : kLeastDampedShiftsHz) out.shifts.emplace_back(0.0, 2.0 * kPi * f);
      }
      // g_y and E_xx are checked as reduce_sparse does: the pencil's eigenvalues are A's only
      // where both are regular.
      lin.gy_rcond = check_sparse_blocks(dae, sj, y);
      out.eigen = out.shifts.size() == 1
                      ? eigen_near(sj, out.shifts.front(), k, &out.shift_invert)
                      : eigen_near_shifts(sj, out.shifts, std::min(n_states - 2, std::max(k, 10)),
                                          &out.shift_invert);
    } else {
      lin = reduce_sparse(dae, sj, y);
    }
  } else {
    lin = linearise(dae, y, yp);
  }
  out.algebraic = static_cast<int>(lin.algebraic.size());
  out.gy_rcond = lin.gy_rcond;
  const auto& all = m.devices().all;
  for (int k : lin.states) {
    SmallSignalState st;
    st.name = names[static_cast<std::size_t>(k)];
    for (std::size_t i = 0; i < all.size(); ++i) {
      const int off = m.device_offset(i);
      if (k >= off && k < off + all[i]->rms_size()) {
        st.device = all[i]->name();
        const VariableInfo& v = all[i]->rms_variables()[static_cast<std::size_t>(k - off)];
        st.variable = v.name;
        st.unit = v.unit;
      }
    }
    st.value = y[static_cast<std::size_t>(k)];
    st.derivative = yp[static_cast<std::size_t>(k)];
    out.states.push_back(std::move(st));
  }
  if (!shifted) out.eigen = eigen_analysis(lin.a);
  out.least = least_damped(out.eigen, o.modes);
  if (shifted)
    out.notes.push_back(
        sigma_given.empty()
            ? fmt::format("{} states: the eigenvalues nearest {} shifts j·2π·f (f from {} to {} "
                          "Hz) by shift-and-invert, not all of them; a mode far from every shift "
                          "is not seen (--sigma targets one)",
                          n_states, out.shifts.size(), number_text(kLeastDampedShiftsHz.front()),
                          number_text(kLeastDampedShiftsHz.back()))
            : fmt::format("the {} eigenvalues nearest the shift {} by shift-and-invert (a "
                          "complex one with its conjugate), not all {}",
                          out.eigen.modes.size(), printable(o.sigma), n_states));
  for (const Mode& md : out.eigen.modes)
    if (md.zero) {
      out.notes.push_back(
          "a zero eigenvalue: a state the equations leave free (the common angle of a network "
          "without an infinite bus, an integrator without feedback); left out of the "
          "least-damped modes");
      break;
    }
  {
    std::vector<std::string> defective;
    for (const Mode& md : out.eigen.modes)
      if (md.condition > kDefectiveCondition)
        defective.push_back(
            md.lambda.imag() == 0.0
                ? fmt::format("{:.6g}", md.lambda.real())
                : fmt::format("{:.6g}{:+.6g}j", md.lambda.real(), md.lambda.imag()));
    if (!defective.empty())
      out.notes.push_back(fmt::format(
          "ill-conditioned eigenvalues (condition above 1e3: nearly defective, a repeated "
          "eigenvalue without a full set of eigenvectors, e.g. identical lags in cascade): {}; "
          "they are sensitive to the model's data and their participation factors mean little",
          join(defective)));
  }
  for (const SmallSignalDevice& d : out.devices)
    for (const auto& [g, v] : d.limits)
      if (std::fabs(v) < 1e-6)
        out.notes.push_back(
            fmt::format("{}: at the corner of its limit {} (guard {:.2g}): the "
                        "linearisation is one-sided there",
                        d.name, g, v));
  if (at_time) engine_check(s, m, t_req, y, out);
  return out;
}

// ---- Output -----------------------------------------------------------------------------------

namespace {

nlohmann::json mode_json(const Mode& m) {
  return {{"re", m.lambda.real()},
          {"im", m.lambda.imag()},
          {"frequency_hz", m.frequency_hz},
          {"damping_ratio", m.damping_ratio},
          {"zero", m.zero},
          {"condition", m.condition}};
}

// The states in order of participation, those with at least `min_share` of the largest.
std::vector<std::pair<std::size_t, double>> dominant(const Mode& m, double min_share,
                                                     std::size_t at_most) {
  std::vector<std::pair<std::size_t, double>> p;
  for (std::size_t k = 0; k < m.participation.size(); ++k) p.emplace_back(k, m.participation[k]);
  std::stable_sort(p.begin(), p.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  const double top = p.empty() ? 0.0 : p.front().second;
  std::vector<std::pair<std::size_t, double>> out;
  for (const auto& e : p) {
    if (out.size() >= at_most || e.second < min_share * top) break;
    out.push_back(e);
  }
  return out;
}

}  // namespace

nlohmann::json smallsignal_json(const SmallSignalResult& r) {
  nlohmann::json devices = nlohmann::json::array();
  for (const SmallSignalDevice& d : r.devices) {
    nlohmann::json modes = nlohmann::json::object(), limits = nlohmann::json::object();
    for (const auto& [k, v] : d.modes) modes[k] = v;
    for (const auto& [k, v] : d.limits) limits[k] = v;
    devices.push_back({{"name", d.name},
                       {"kind", d.kind},
                       {"description", d.description},
                       {"modes", modes},
                       {"limits", limits}});
  }
  nlohmann::json op = {{"at", r.at}, {"t_s", r.t_s}, {"devices", devices}};
  if (!r.fault.empty()) op["fault"] = r.fault;
  op["max_state_derivative"] = r.max_state_derivative;
  if (r.engine_check_difference >= 0.0)
    op["rms_engine_check"] = {{"max_relative_difference", r.engine_check_difference},
                              {"channel", r.engine_check_channel}};
  nlohmann::json states = nlohmann::json::array();
  for (const SmallSignalState& s : r.states)
    states.push_back({{"name", s.name},
                      {"device", s.device},
                      {"variable", s.variable},
                      {"unit", s.unit},
                      {"value", s.value},
                      {"derivative", s.derivative}});
  nlohmann::json eig = nlohmann::json::array(), part = nlohmann::json::array();
  for (const Mode& m : r.eigen.modes) {
    eig.push_back(mode_json(m));
    part.push_back(m.participation);
  }
  nlohmann::json least = nlohmann::json::array();
  for (int i : r.least) {
    const Mode& m = r.eigen.modes[static_cast<std::size_t>(i)];
    nlohmann::json j = mode_json(m);
    j["index"] = i;
    nlohmann::json dom = nlohmann::json::array();
    for (const auto& [k, p] : dominant(m, 0.1, 6))
      dom.push_back({{"state", r.states[k].name}, {"participation", p}});
    j["dominant_states"] = dom;
    // The right eigenvector, scaled so that its largest component is 1∠0°.
    Eigen::Index big = 0;
    m.right.cwiseAbs().maxCoeff(&big);
    const std::complex<double> ref = m.right(big);
    nlohmann::json shape = nlohmann::json::array();
    for (Eigen::Index k = 0; k < m.right.size(); ++k) {
      const std::complex<double> c = m.right(k) / ref;
      shape.push_back({{"state", r.states[static_cast<std::size_t>(k)].name},
                       {"magnitude", std::abs(c)},
                       {"angle_deg", rad_to_deg(std::arg(c))}});
    }
    j["mode_shape"] = shape;
    least.push_back(j);
  }
  double max_re = -std::numeric_limits<double>::infinity();
  for (const Mode& m : r.eigen.modes)
    if (!m.zero) max_re = std::max(max_re, m.lambda.real());
  nlohmann::json j = {{"scenario", r.scenario},
                      {"operating_point", op},
                      {"equilibrium", r.equilibrium},
                      {"equilibrium_note", r.equilibrium_note},
                      {"variables", r.variables},
                      {"algebraic_eliminated", r.algebraic},
                      {"states", states},
                      {"eigenvalues", eig},
                      {"participation", part},
                      {"least_damped", least},
                      {"notes", r.notes}};
  if (!r.eigen.modes.empty()) {
    j["stable"] = max_re < 0.0;
    j["max_real_part"] = std::isfinite(max_re) ? nlohmann::json(max_re) : nlohmann::json();
    j["gy_reciprocal_condition"] =
        r.gy_rcond >= 0.0 ? nlohmann::json(r.gy_rcond) : nlohmann::json();
    nlohmann::json shifts = nlohmann::json::array();
    for (const auto& z : r.shifts) shifts.push_back({{"re", z.real()}, {"im", z.imag()}});
    nlohmann::json method = {
        {"eigenvalues", r.eigen_method}, {"jacobian", r.jacobian}, {"states", r.states.size()}};
    if (r.jacobian == "sparse") method["jacobian_groups"] = r.jacobian_groups;
    if (r.eigen_method == "shift_invert") {
      method["shifts"] = shifts;
      method["factorisations"] = r.shift_invert.factorisations;
      method["arnoldi_operations"] = r.shift_invert.arnoldi_operations;
    }
    j["method"] = method;
  }
  return j;
}

std::string smallsignal_table(const SmallSignalResult& r) {
  std::string out = fmt::format("{}: small-signal analysis at {}{}{}\n", r.scenario,
                                r.at == "t" ? fmt::format("t = {} s", number_text(r.t_s)) : r.at,
                                r.fault.empty() ? "" : " (fault " + r.fault + ")",
                                r.equilibrium ? ", an equilibrium" : "");
  out += "  " + r.equilibrium_note + "\n";
  for (const SmallSignalDevice& d : r.devices) {
    std::string modes;
    for (const auto& [k, v] : d.modes) modes += fmt::format(" {}={}", k, v ? "on" : "off");
    std::string limits;
    for (const auto& [k, v] : d.limits) limits += fmt::format(" {}={:.4g}", k, v);
    out += fmt::format(
        "  {} {}:{}{}\n    {}\n", d.kind, d.name, modes,
        limits.empty() ? "" : (modes.empty() ? " limiter guards:" : ";  limiter guards:") + limits,
        d.description);
  }
  if (r.eigen.modes.empty()) {
    for (const auto& n : r.notes) out += "  note: " + n + "\n";
    return out;
  }
  out += fmt::format(
      "  {} variables: {} states, {} algebraic eliminated ({} Jacobian{}; {})\n\n", r.variables,
      r.states.size(), r.algebraic, r.jacobian,
      r.jacobian == "sparse" ? fmt::format(", {} column groups", r.jacobian_groups) : "",
      r.eigen_method == "dense"
          ? "every eigenvalue, dense"
          : fmt::format("{} eigenvalues by shift-and-invert", r.eigen.modes.size()));
  out += fmt::format("  {:>4}  {:>14}  {:>14}  {:>10}  {:>8}\n", "#", "re (1/s)", "im (rad/s)",
                     "f (Hz)", "zeta");
  for (std::size_t i = 0; i < r.eigen.modes.size(); ++i) {
    const Mode& m = r.eigen.modes[i];
    out += fmt::format("  {:>4}  {:>14.6g}  {:>14.6g}  {:>10.4f}  {:>8.4f}{}\n", i + 1,
                       m.lambda.real(), m.lambda.imag(), m.frequency_hz, m.damping_ratio,
                       m.zero ? "  (zero)" : "");
  }
  if (!r.least.empty()) {
    out += "\n  least-damped modes and their dominant states (participation):\n";
    for (int i : r.least) {
      const Mode& m = r.eigen.modes[static_cast<std::size_t>(i)];
      std::string dom;
      for (const auto& [k, p] : dominant(m, 0.1, 4))
        dom += fmt::format("{}{} {:.3f}", dom.empty() ? "" : ", ", r.states[k].name, p);
      const std::string value =
          m.lambda.imag() == 0.0
              ? fmt::format("{:.6g}", m.lambda.real())
              : fmt::format("{:.6g} ± j{:.6g}", m.lambda.real(), std::fabs(m.lambda.imag()));
      out += fmt::format("  {:>4}  {} ({:.4f} Hz, zeta {:.4f}): {}\n", i + 1, value, m.frequency_hz,
                         m.damping_ratio, dom);
    }
  }
  for (const auto& n : r.notes) out += "  note: " + n + "\n";
  return out;
}

}  // namespace ibrsim
