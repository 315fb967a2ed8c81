#include "rms/rms_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iterator>
#include <limits>
#include <memory>
#include <optional>

#include <fmt/format.h>
#include <ida/ida.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "analysis/metrics.h"
#include "core/error.h"
#include "core/text.h"
#include "rms/dense_lu.h"
#include "rms/rms_model.h"
#include "rms/steady_state.h"

namespace ibrsim {

namespace {

// What IDA's callbacks see: the model, and the Jacobian by grouped differences.
struct IdaUser {
  const RmsModel* model = nullptr;
  void* mem = nullptr;
  double rtol = 0.0, atol = 0.0;
  std::vector<std::vector<int>> rows_of;  // structural pattern, per column
  std::vector<std::vector<int>> groups;   // columns that share no row
  std::vector<double> y, yp, r, inc;      // scratch of jacobian_fn
};

int residual_fn(sunrealtype t, N_Vector y, N_Vector yp, N_Vector r, void* data) {
  static_cast<const IdaUser*>(data)->model->residual(t, N_VGetArrayPointer(y),
                                                     N_VGetArrayPointer(yp), N_VGetArrayPointer(r));
  return 0;
}

int root_fn(sunrealtype t, N_Vector y, N_Vector /*yp*/, sunrealtype* g, void* data) {
  static_cast<const IdaUser*>(data)->model->roots(t, N_VGetArrayPointer(y), g);
  return 0;
}

// Greedy colouring: each column joins the first group none of whose columns shares a row with it.
std::vector<std::vector<int>> column_groups(const std::vector<std::vector<int>>& rows_of, int n) {
  std::vector<std::vector<int>> groups;
  std::vector<std::vector<bool>> used;  // rows taken, per group
  for (int j = 0; j < n; ++j) {
    std::size_t g = 0;
    for (; g < groups.size(); ++g) {
      bool free = true;
      for (int i : rows_of[j]) free = free && !used[g][i];
      if (free) break;
    }
    if (g == groups.size()) {
      groups.emplace_back();
      used.emplace_back(n, false);
    }
    groups[g].push_back(j);
    for (int i : rows_of[j]) used[g][i] = true;
  }
  return groups;
}

// J = ∂F/∂y + cj·∂F/∂y' by differences, one residual per group of structurally independent
// columns instead of one per column (Curtis-Powell-Reid). The increments are IDA's own
// (idaLsDenseDQJac): max(√ε·max(|y_j|, |h·y'_j|), 1/ewt_j), signed like h·y'_j.
int jacobian_fn(sunrealtype t, sunrealtype cj, N_Vector yy, N_Vector ypv, N_Vector rr,
                SUNMatrix jac, void* data, N_Vector, N_Vector, N_Vector) {
  IdaUser& u = *static_cast<IdaUser*>(data);
  const double* y = N_VGetArrayPointer(yy);
  const double* yp = N_VGetArrayPointer(ypv);
  const double* r0 = N_VGetArrayPointer(rr);
  double h = 0.0;
  IDAGetCurrentStep(u.mem, &h);
  const double srur = std::sqrt(std::numeric_limits<double>::epsilon());
  SUNMatZero(jac);
  const auto n = static_cast<std::size_t>(u.rows_of.size());
  u.y.assign(y, y + n);
  u.yp.assign(yp, yp + n);
  u.r.resize(n);
  u.inc.resize(n);
  for (const auto& g : u.groups) {
    for (int j : g) {
      double d = std::max(srur * std::max(std::fabs(y[j]), std::fabs(h * yp[j])),
                          u.rtol * std::fabs(y[j]) + u.atol);
      if (h * yp[j] < 0.0) d = -d;
      d = (y[j] + d) - y[j];
      u.inc[j] = d;
      u.y[j] = y[j] + d;
      u.yp[j] = yp[j] + cj * d;
    }
    u.model->residual(t, u.y.data(), u.yp.data(), u.r.data());
    for (int j : g) {
      for (int i : u.rows_of[j]) SM_ELEMENT_D(jac, i, j) = (u.r[i] - r0[i]) / u.inc[j];
      u.y[j] = y[j];
      u.yp[j] = yp[j];
    }
  }
  return 0;
}

void error_fn(int /*code*/, const char* /*module*/, const char* function, char* msg, void* data) {
  *static_cast<std::string*>(data) = fmt::format("{}: {}", function, msg);
}

// RAII owner of the SUNDIALS objects of one run.
struct Ida {
  SUNContext ctx = nullptr;
  void* mem = nullptr;
  N_Vector y = nullptr, yp = nullptr, id = nullptr;
  SUNMatrix a = nullptr;
  SUNLinearSolver ls = nullptr;
  ~Ida() {
    if (ls) SUNLinSolFree(ls);
    if (a) SUNMatDestroy(a);
    if (id) N_VDestroy(id);
    if (yp) N_VDestroy(yp);
    if (y) N_VDestroy(y);
    if (mem) IDAFree(&mem);
    if (ctx) SUNContext_Free(&ctx);
  }
};

void check_flag(int flag, const char* what) {
  IBRSIM_CHECK(flag >= 0, fmt::format("SUNDIALS call {} failed with flag {}", what, flag));
}

struct TimeEvent {
  double t;
  std::size_t fault;
  bool apply;  // true: fault applied, false: cleared
};

}  // namespace

SimulationResult simulate_rms(const Scenario& s, const RmsOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  const GflConverterParams& conv = s.select_converter(options.converter);
  const auto sel = static_cast<std::size_t>(&conv - s.converters.data());
  const SimulationParams& sim = s.simulation;

  PortNetwork ports(s);
  const SteadyState ss = solve_steady_state(s, ports);
  RmsModel model(s, ports, ss);
  const int n = model.size();

  // Time events: fault application and clearing, in order.
  std::vector<TimeEvent> tev;
  for (std::size_t f = 0; f < s.faults.size(); ++f) {
    tev.push_back({s.faults[f].start_s, f, true});
    if (s.faults[f].clearing_s() < sim.t_end_s) tev.push_back({s.faults[f].clearing_s(), f, false});
  }
  std::stable_sort(tev.begin(), tev.end(), [](const auto& a, const auto& b) { return a.t < b.t; });

  SimulationResult res;
  res.engine = "rms";
  res.converter = conv.name;
  TimeSeries& ts = res.series;
  ts.columns = simulation_columns(s, conv);
  const double sb = s.base.s_base_mva;
  // States right after each event: not part of the uniform output, but the metrics see them, so
  // that a peak at a jump (e.g. right after clearing) does not depend on the output step.
  std::vector<std::vector<double>> event_rows;
  auto record = [&](double t, const double* y) {
    const ConverterView v = model.converter(sel, y);
    const LvrtMode mode = model.logic()[sel].mode;
    std::vector<double> row{t,
                            rad_to_deg(v.delta),
                            v.omega,
                            rad_to_deg(wrap_pi(std::arg(v.v) - v.delta)),
                            std::abs(v.v),
                            v.p_pu * sb,
                            v.q_pu * sb,
                            v.i.d,
                            v.i.q,
                            mode.lvrt_active ? 1.0 : 0.0,
                            mode.decoupled_active ? 1.0 : 0.0};
    if (conv.dc_link.enabled) row.push_back(v.u_dc);
    for (std::size_t m = 0; m < s.motors.size(); ++m) {
      row.push_back(model.motor_slip(m, y));
      row.push_back(1.0 - model.motor_slip(m, y));
    }
    ts.rows.push_back(std::move(row));
  };

  std::vector<double> y = model.initial_y(), yp(n, 0.0);
  model.settle(0.0, y, yp);

  Ida ida;
  std::string last_error;
  check_flag(SUNContext_Create(nullptr, &ida.ctx), "SUNContext_Create");
  ida.y = N_VNew_Serial(n, ida.ctx);
  ida.yp = N_VNew_Serial(n, ida.ctx);
  ida.id = N_VNew_Serial(n, ida.ctx);
  // Fused vector kernels: IDA's many operations on these short vectors in single loops.
  N_VEnableFusedOps_Serial(ida.y, SUNTRUE);
  N_VEnableFusedOps_Serial(ida.yp, SUNTRUE);
  std::copy(y.begin(), y.end(), N_VGetArrayPointer(ida.y));
  std::copy(yp.begin(), yp.end(), N_VGetArrayPointer(ida.yp));
  std::copy(model.differential().begin(), model.differential().end(), N_VGetArrayPointer(ida.id));
  ida.mem = IDACreate(ida.ctx);
  IBRSIM_CHECK(ida.mem != nullptr, "IDACreate failed");
  check_flag(IDASetErrHandlerFn(ida.mem, error_fn, &last_error), "IDASetErrHandlerFn");
  check_flag(IDAInit(ida.mem, residual_fn, 0.0, ida.y, ida.yp), "IDAInit");
  check_flag(IDASStolerances(ida.mem, sim.rtol, sim.atol), "IDASStolerances");
  IdaUser user;
  user.model = &model;
  user.mem = ida.mem;
  user.rtol = sim.rtol;
  user.atol = sim.atol;
  user.rows_of = model.jacobian_pattern();
  user.groups = column_groups(user.rows_of, n);
  check_flag(IDASetUserData(ida.mem, &user), "IDASetUserData");
  ida.a = SUNDenseMatrix(n, n, ida.ctx);
  ida.ls = make_dense_lu_solver(n, ida.ctx);
  check_flag(IDASetLinearSolver(ida.mem, ida.ls, ida.a), "IDASetLinearSolver");
  check_flag(IDASetJacFn(ida.mem, jacobian_fn), "IDASetJacFn");
  check_flag(IDASetId(ida.mem, ida.id), "IDASetId");
  // Algebraic variables are solved exactly by the corrector; leaving them out of the local error
  // test keeps a limiter with an infinite slope (I_cd = √(I_max² − I_cq²) as I_cq leaves −I_max)
  // from driving the step to zero right after the kink is located.
  check_flag(IDASetSuppressAlg(ida.mem, SUNTRUE), "IDASetSuppressAlg");
  check_flag(IDASetMaxStep(ida.mem, sim.max_step_s), "IDASetMaxStep");
  check_flag(IDASetMaxNumSteps(ida.mem, 200000), "IDASetMaxNumSteps");
  if (model.num_roots() > 0)
    check_flag(IDARootInit(ida.mem, model.num_roots(), root_fn), "IDARootInit");

  long steps = 0;
  // h0 = 0: IDA's own estimate of the first step.
  auto restart = [&](double t, bool jumped, double h0) {
    long nst = 0;
    IDAGetNumSteps(ida.mem, &nst);
    steps += nst;
    double* py = N_VGetArrayPointer(ida.y);
    y.assign(py, py + n);
    if (jumped) {
      const std::string what = model.settle(t, y, yp);
      if (!what.empty()) res.events.push_back(fmt::format("t = {:.6f} s: {}", t, what));
    } else {
      model.make_consistent(t, y, yp);
    }
    std::copy(y.begin(), y.end(), py);
    std::copy(yp.begin(), yp.end(), N_VGetArrayPointer(ida.yp));
    check_flag(IDAReInit(ida.mem, t, ida.y, ida.yp), "IDAReInit");
    check_flag(IDASetInitStep(ida.mem, h0), "IDASetInitStep");
    record(t, py);
    event_rows.push_back(std::move(ts.rows.back()));
    ts.rows.pop_back();
  };

  record(0.0, N_VGetArrayPointer(ida.y));
  const double h_out = sim.output_step_s, t_end = sim.t_end_s;
  const double eps = 1e-12 * std::max(1.0, t_end);
  long k_out = 1;
  std::size_t next_ev = 0;
  std::vector<int> found(std::max(1, model.num_roots()));
  int events_here = 0;
  double last_event_t = -1.0;
  double t = 0.0;
  std::optional<double> stopped_at;
  // One step at a time: the outputs inside each step come from IDA's own interpolant
  // (IDAGetDky), so IDA checks the roots once per step instead of once per output point.
  N_Vector yout = N_VClone(ida.y);
  struct VecGuard {
    N_Vector v;
    ~VecGuard() { N_VDestroy(v); }
  } yout_guard{yout};
  while (t < t_end - eps) {
    const double t_stop = next_ev < tev.size() ? std::min(tev[next_ev].t, t_end) : t_end;
    check_flag(IDASetStopTime(ida.mem, t_stop), "IDASetStopTime");
    double tret = t;
    const int flag = IDASolve(ida.mem, t_stop, &tret, ida.y, ida.yp, IDA_ONE_STEP);
    if (flag < 0) {
      throw NumericalError(tret, model.describe(N_VGetArrayPointer(ida.y)),
                           fmt::format("the RMS solver (IDA) failed: {} (flag {}); last event: {}",
                                       last_error.empty() ? "no message" : last_error, flag,
                                       res.events.empty() ? "none" : res.events.back()));
    }
    t = tret;
    bool stop = false;
    for (double t_out = std::min(static_cast<double>(k_out) * h_out, t_end); t_out <= t + eps;
         t_out = std::min(static_cast<double>(k_out) * h_out, t_end)) {
      if (t_out >= t - eps) {
        record(t_out, N_VGetArrayPointer(ida.y));
      } else {
        check_flag(IDAGetDky(ida.mem, t_out, 0, yout), "IDAGetDky");
        record(t_out, N_VGetArrayPointer(yout));
      }
      ++k_out;
      if (options.stop_when && options.stop_when(ts.rows.back())) {
        stop = true;
        break;
      }
      if (t_out >= t_end) break;
    }
    if (stop) {
      stopped_at = t;
      break;
    }
    bool changed = false, jumped = false;
    double h_kink = 0.0;
    if (flag == IDA_ROOT_RETURN) {
      check_flag(IDAGetRootInfo(ida.mem, found.data()), "IDAGetRootInfo");
      const RootOutcome out = model.on_roots(t, N_VGetArrayPointer(ida.y), found.data());
      if (!out.what.empty()) res.events.push_back(fmt::format("t = {:.6f} s: {}", t, out.what));
      // IDA restarts at every root: its BDF history is not smooth across the instant. After a
      // limiter kink (a jump in a derivative only) it restarts with the step it last used
      // rather than its cautious first-step estimate (fewer steps, same accuracy: the error
      // test still applies); after a discrete root (LVRT logic) with its own estimate.
      changed = true;
      if (!out.discrete) IDAGetLastStep(ida.mem, &h_kink);
      // Guard against chattering between two modes at one instant.
      if (std::fabs(t - last_event_t) < 1e-9) {
        if (++events_here > 100)
          throw NumericalError(t, model.describe(N_VGetArrayPointer(ida.y)),
                               "event chattering: the LVRT logic switches back and forth without "
                               "time advancing");
      } else {
        events_here = 0;
      }
      last_event_t = t;
    }
    while (next_ev < tev.size() && tev[next_ev].t <= t + eps) {
      const TimeEvent& e = tev[next_ev++];
      std::vector<bool> active = model.faults(), tripped = model.tripped();
      active[e.fault] = e.apply;
      const FaultParams& fp = s.faults[e.fault];
      if (!e.apply && !fp.trip_branches.empty()) tripped[e.fault] = true;
      model.set_faults(active, tripped);
      res.events.push_back(fmt::format("t = {:.6f} s: {}", t, fault_event_text(s, fp, e.apply)));
      jumped = true;
    }
    if ((changed || jumped) && t < t_end - eps) restart(t, jumped, jumped ? 0.0 : h_kink);
  }
  long nst = 0;
  IDAGetNumSteps(ida.mem, &nst);
  res.steps = steps + nst;

  MetricContext mc;
  if (!s.faults.empty()) {
    mc.fault_start_s = s.faults.front().start_s;
    mc.clearing_s = s.faults.front().clearing_s();
  }
  mc.delta0_deg = rad_to_deg(ss.converter_delta[sel]);
  TimeSeries merged;
  merged.columns = ts.columns;
  merged.rows.reserve(ts.rows.size() + event_rows.size());
  std::merge(ts.rows.begin(), ts.rows.end(), event_rows.begin(), event_rows.end(),
             std::back_inserter(merged.rows),
             [](const auto& a, const auto& b) { return a[0] < b[0]; });
  res.summary = compute_metrics(merged, mc);
  res.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  res.summary["engine"] = "rms";
  if (stopped_at) res.summary["stopped_early_s"] = *stopped_at;
  res.summary["steps"] = res.steps;
  res.summary["wall_time_s"] = res.wall_time_s;
  return res;
}

}  // namespace ibrsim
