#include "rms/rms_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <new>
#include <optional>

#include <fmt/format.h>
#include <ida/ida.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include "core/error.h"
#include "rms/bus_channels.h"
#include "rms/ida_handle.h"
#include "rms/rms_model.h"
#include "rms/rms_setup.h"
#include "rms/sequence_channels.h"
#include "rms/serial_ops.h"
#include "sim/outputs.h"
#include "sim/power_flow_init.h"
#include "sim/steady_state.h"

namespace ibrsim {

namespace {

// What IDA's callbacks see: the model, and the linear-solver piece.
struct IdaUser {
  const RmsModel* model = nullptr;
  JacobianPiece* jacobian = nullptr;
};

// A residual that is not finite is a recoverable failure: IDA cuts its step and retries.
int residual_fn(sunrealtype t, N_Vector y, N_Vector yp, N_Vector r, void* data) {
  return static_cast<const IdaUser*>(data)->model->residual(
             t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), N_VGetArrayPointer(r))
             ? 0
             : 1;
}

int root_fn(sunrealtype t, N_Vector y, N_Vector /*yp*/, sunrealtype* g, void* data) {
  const IdaUser& u = *static_cast<const IdaUser*>(data);
  u.model->roots(t, N_VGetArrayPointer(y), g);
  for (int k = 0; k < u.model->num_roots(); ++k)
    if (!std::isfinite(g[k])) return -1;  // unrecoverable: reported as a numerical failure
  return 0;
}

int jacobian_fn(sunrealtype t, sunrealtype cj, N_Vector yy, N_Vector ypv, N_Vector rr,
                SUNMatrix jac, void* data, N_Vector, N_Vector, N_Vector) {
  return static_cast<IdaUser*>(data)->jacobian->evaluate(t, cj, yy, ypv, rr, jac);
}

// IDA's own messages stay inside: the user gets ours (ida_failure).
void error_fn(int, const char*, const char*, char*, void*) {}

// What a failed IDASolve means, in the user's terms.
std::string ida_failure(int flag, double h) {
  switch (flag) {
    case IDA_TOO_MUCH_ACC:
      return "the requested accuracy (simulation.rtol, atol) cannot be reached";
    case IDA_ERR_FAIL:
      return fmt::format(
          "the local error test failed repeatedly at step {:.3g} s: the state changes faster "
          "than the solver can follow (a discontinuity the model does not locate, or dynamics "
          "far faster than the rest)",
          h);
    case IDA_CONV_FAIL:
    case IDA_NLS_FAIL:
      return fmt::format(
          "the Newton iteration failed to converge repeatedly at step {:.3g} s: the algebraic "
          "(network and control) equations lost their solution",
          h);
    case IDA_LINIT_FAIL:
    case IDA_LSETUP_FAIL:
    case IDA_LSOLVE_FAIL:
      return "the Jacobian of the model is singular";
    case IDA_RES_FAIL:
    case IDA_REP_RES_ERR:
    case IDA_FIRST_RES_FAIL:
    case IDA_NO_RECOVERY:
      return "the model's equations became non-finite (NaN or infinity) and did not recover";
    case IDA_RTFUNC_FAIL:
      return "the event (guard) functions became non-finite";
    default:
      return fmt::format("the solver stopped (IDA flag {})", flag);
  }
}

// The SUNDIALS set-up of a run: IDA on the model's DAE from (y, y') at t = 0, the linear-solver
// piece attached, the algebraic variables out of the error test, the model's root functions.
void set_up_ida(Ida& ida, IdaUser& user, JacobianPiece& jacobian, const RmsModel& model,
                const SimulationParams& sim, const std::vector<double>& y,
                const std::vector<double>& yp) {
  const int n = model.size();
  check_flag(SUNContext_Create(nullptr, &ida.ctx), "SUNContext_Create");
  ida.y = check_ptr(N_VNew_Serial(n, ida.ctx), "N_VNew_Serial");
  ida.yp = check_ptr(N_VNew_Serial(n, ida.ctx), "N_VNew_Serial");
  ida.id = check_ptr(N_VNew_Serial(n, ida.ctx), "N_VNew_Serial");
  // Fused vector kernels: IDA's many operations on these short vectors in single loops.
  N_VEnableFusedOps_Serial(ida.y, SUNTRUE);
  N_VEnableFusedOps_Serial(ida.yp, SUNTRUE);
  // Compiled vector operations (Debian's SUNDIALS is built without optimisation); yout and
  // IDA's own vectors are clones of y and inherit them.
  for (N_Vector v : {ida.y, ida.yp, ida.id}) use_compiled_serial_ops(v);
  ida.yout = check_ptr(N_VClone(ida.y), "N_VClone");
  std::copy(y.begin(), y.end(), N_VGetArrayPointer(ida.y));
  std::copy(yp.begin(), yp.end(), N_VGetArrayPointer(ida.yp));
  std::copy(model.differential().begin(), model.differential().end(), N_VGetArrayPointer(ida.id));
  ida.mem = check_ptr(IDACreate(ida.ctx), "IDACreate");
  check_flag(IDASetErrHandlerFn(ida.mem, error_fn, nullptr), "IDASetErrHandlerFn");
  check_flag(IDAInit(ida.mem, residual_fn, 0.0, ida.y, ida.yp), "IDAInit");
  check_flag(IDASStolerances(ida.mem, sim.rtol, sim.atol), "IDASStolerances");
  user.model = &model;
  user.jacobian = &jacobian;
  check_flag(IDASetUserData(ida.mem, &user), "IDASetUserData");
  jacobian.attach(ida, jacobian_fn);
  check_flag(IDASetId(ida.mem, ida.id), "IDASetId");
  // Algebraic variables are solved exactly by the corrector; leaving them out of the local error
  // test keeps a limiter with an infinite slope (I_cd = √(I_max² − I_cq²) as I_cq leaves −I_max)
  // from driving the step to zero right after the kink is located.
  check_flag(IDASetSuppressAlg(ida.mem, SUNTRUE), "IDASetSuppressAlg");
  check_flag(IDASetMaxStep(ida.mem, sim.max_step_s), "IDASetMaxStep");
  if (model.num_roots() > 0) {
    check_flag(IDARootInit(ida.mem, model.num_roots(), root_fn), "IDARootInit");
    std::vector<int> dir = model.root_directions();
    check_flag(IDASetRootDirection(ida.mem, dir.data()), "IDASetRootDirection");
  }
}

std::string event_text(double t, const std::string& what) {
  return fmt::format("t = {:.6f} s: {}", t, what);
}

// The summary of a run from the rows of the output grid and the rows right after each event:
// the metrics see both, so that a peak at a jump (e.g. right after clearing) does not depend on
// the output step; the series keeps the output grid. The rows are moved, not copied, into the
// merged table and back.
nlohmann::json summarize_with_event_rows(const Scenario& s, const DeviceSet& devices,
                                         const OutputLayout& layout, TimeSeries& ts,
                                         std::vector<std::vector<double>>& event_rows) {
  TimeSeries merged;
  merged.columns = ts.columns;
  merged.rows.reserve(ts.rows.size() + event_rows.size());
  std::vector<bool> on_grid;
  on_grid.reserve(ts.rows.size() + event_rows.size());
  for (std::size_t i = 0, j = 0; i < ts.rows.size() || j < event_rows.size();) {
    const bool grid =
        j == event_rows.size() || (i < ts.rows.size() && !(event_rows[j][0] < ts.rows[i][0]));
    merged.rows.push_back(std::move(grid ? ts.rows[i++] : event_rows[j++]));
    on_grid.push_back(grid);
  }
  nlohmann::json summary = summarize(s, devices, layout, merged, 0.0);
  ts.rows.clear();
  for (std::size_t k = 0; k < merged.rows.size(); ++k)
    if (on_grid[k]) ts.rows.push_back(std::move(merged.rows[k]));
  return summary;
}

// One run of the RMS engine: the model of the scenario, IDA's state on it (with the linear-solver
// piece), and the series. simulate_rms is its loop. Not copyable: the model points into it.
class RmsRun {
 public:
  RmsRun(const Scenario& s, const RmsOptions& options);
  RmsRun(const RmsRun&) = delete;
  RmsRun& operator=(const RmsRun&) = delete;

  // The initial state settled, IDA set up on it, the first output row.
  void start();
  bool before_end() const { return t_ < t_end_ - eps_; }
  // The faults due now applied or cleared, and IDA restarted on the new topology.
  void apply_time_events();
  // One IDA step, to the next time event at most. Throws NumericalError when IDA fails, the
  // step budget is spent or a state leaves its bounds.
  struct Step {
    double t;
    bool at_root;  // IDA stopped at a root of a guard
  };
  Step step();
  // The output rows up to t (IDA's time) from IDA's interpolant; true when stop_when ended the
  // run.
  bool record_outputs_up_to(double t);
  // The guards that crossed at t acted on, and IDA restarted.
  void handle_roots(double t);
  SimulationResult finish(std::chrono::steady_clock::time_point wall_start);
  void set_up_took(std::chrono::steady_clock::duration d) {
    res_.setup_s = std::chrono::duration<double>(d).count();
  }

 private:
  // Re-initialises IDA at t from the present state made consistent: after a time event (the
  // topology changed; `cleared`: a fault cleared, which the devices are told once the network
  // equations hold again) and after a discrete action, the devices' modes are settled too;
  // after a kink only the algebraic equations are re-solved. h0 = 0: IDA's own first-step
  // estimate.
  enum class Restart { kKink, kDiscrete, kTopology };
  void restart(double t, double h0, Restart why, bool cleared);
  void record(double t, const double* y);
  const std::vector<double>& last_full_row() const {
    return layout_.records_all() ? res_.series.rows.back() : full_row_;
  }
  void add_event(double t, const std::string& what) {
    if (!what.empty()) res_.events.push_back(event_text(t, what));
  }
  long total_steps() const;
  [[noreturn]] void fail(double at, const std::string& why,
                         NumericalError::Kind kind = NumericalError::Kind::kSolver) const;

  const Scenario& s_;
  const SimulationParams& sim_;
  const RmsOptions& options_;
  DeviceSet devices_;
  const OutputLayout layout_;
  RmsNetwork net_;
  RmsModel model_;
  const int n_;
  const std::vector<TimeEvent> tev_;
  SimulationResult res_;
  std::optional<RmsBusChannels> bus_channels_;
  std::optional<RmsSequenceChannels> sequence_channels_;  // a scenario with an unbalanced fault
  // States right after each event: not part of the uniform output, but the metrics see them.
  std::vector<std::vector<double>> event_rows_;
  // The last row computed, every column (what stop_when reads), when the series keeps only
  // some of them.
  std::vector<double> full_row_;
  std::vector<double> y_, yp_;  // the state at a restart, made consistent

  std::unique_ptr<JacobianPiece> jacobian_;
  IdaUser user_;
  Ida ida_;

  // The work a run may take: steps of the largest allowed size, twenty times over, plus a
  // generous allowance for events; beyond it the dynamics are far faster than the scenario's
  // time scales and the run would take minutes.
  const long step_budget_;
  long steps_ = 0;  // IDA's steps before its last restart
  const double h_out_, t_end_, eps_;
  long k_out_ = 1;  // the next output point: k_out_·h_out_
  std::size_t next_ev_ = 0;
  std::vector<int> found_;
  int events_here_ = 0;
  double last_event_t_ = -1.0;
  double t_ = 0.0;
  std::optional<double> stopped_at_;
};

RmsRun::RmsRun(const Scenario& s, const RmsOptions& options)
    : s_(s),
      sim_(s.simulation),
      options_(options),
      devices_(make_devices(s)),
      layout_(s, devices_, options.converter, /*sequence_channels=*/true),
      net_(set_up_rms_network(s, devices_)),
      model_(s, devices_, *net_.rows, net_.ss.v_node, net_.negative.get()),
      n_(model_.size()),
      tev_(time_events(s)),
      step_budget_(sim_.max_steps > 0
                       ? sim_.max_steps
                       : 200000 + static_cast<long>(20.0 * sim_.t_end_s / sim_.max_step_s)),
      h_out_(sim_.output_step_s),
      t_end_(sim_.t_end_s),
      eps_(1e-12 * std::max(1.0, t_end_)),
      found_(std::max(1, model_.num_roots())) {
  jacobian_ = make_jacobian_piece(model_, net_, sim_.rtol, sim_.atol);
  res_.engine = "rms";
  res_.converter = layout_.selected_name();
  res_.series.columns = layout_.recorded_names();
  res_.written_columns = layout_.written();
  reserve_series(s_, res_.series);
  if (!layout_.buses().empty()) bus_channels_.emplace(s_, devices_, layout_, *net_.rows);
  if (layout_.has_sequence_channels()) sequence_channels_.emplace(s_, devices_, layout_);
}

void RmsRun::start() {
  y_ = model_.initial_y();
  yp_.assign(n_, 0.0);
  add_event(0.0, model_.settle(0.0, y_, yp_));
  set_up_ida(ida_, user_, *jacobian_, model_, sim_, y_, yp_);
  record(0.0, N_VGetArrayPointer(ida_.y));
}

void RmsRun::apply_time_events() {
  bool any = false, cleared = false;
  while (next_ev_ < tev_.size() && tev_[next_ev_].t <= t_ + kEventMergeS) {
    const TimeEvent& e = tev_[next_ev_++];
    std::vector<bool> active = model_.faults(), tripped = model_.tripped();
    active[e.fault] = e.apply;
    const FaultParams& fp = s_.faults[e.fault];
    if (!e.apply && !fp.trip_branches.empty()) tripped[e.fault] = true;
    model_.set_faults(active, tripped);
    res_.events.push_back(event_text(t_, fault_event_text(s_, fp, e.apply)));
    cleared = cleared || !e.apply;
    any = true;
  }
  if (any) restart(t_, 0.0, Restart::kTopology, cleared);
}

RmsRun::Step RmsRun::step() {
  const double t_stop = next_ev_ < tev_.size() ? std::min(tev_[next_ev_].t, t_end_) : t_end_;
  check_flag(IDASetStopTime(ida_.mem, t_stop), "IDASetStopTime");
  double tret = t_;
  // One step at a time: the outputs inside each step come from IDA's own interpolant
  // (IDAGetDky), so IDA checks the roots once per step instead of once per output point.
  const int flag = IDASolve(ida_.mem, t_stop, &tret, ida_.y, ida_.yp, IDA_ONE_STEP);
  if (flag < 0) {
    double h = 0.0;
    IDAGetCurrentStep(ida_.mem, &h);
    // A corrector that no longer converges is the algebraic equations losing their solution.
    fail(tret, ida_failure(flag, h),
         flag == IDA_CONV_FAIL || flag == IDA_NLS_FAIL ? NumericalError::Kind::kNoSolution
                                                       : NumericalError::Kind::kSolver);
  }
  if (total_steps() > step_budget_)
    fail(tret,
         fmt::format("more than {} steps for {:.4g} s of the run (simulation.max_steps): "
                     "the dynamics are far faster than the run's time scales ({} far "
                     "faster than the network, or a state chattering)",
                     step_budget_, tret,
                     model_.devices().converters.empty() ? "a time constant" : "a PLL or a lag"));
  t_ = tret;
  // A state beyond physical bounds (a machine's torque at 1e293 pu) ends the run: the engine
  // never reports it as a result.
  if (const std::string bad = model_.check_states(N_VGetArrayPointer(ida_.y)); !bad.empty())
    throw NumericalError(t_, bad + "; " + model_.describe(N_VGetArrayPointer(ida_.y)),
                         "the RMS solution diverged", NumericalError::Kind::kDiverged);
  return {t_, flag == IDA_ROOT_RETURN};
}

bool RmsRun::record_outputs_up_to(double t) {
  for (double t_out = std::min(static_cast<double>(k_out_) * h_out_, t_end_); t_out <= t + eps_;
       t_out = std::min(static_cast<double>(k_out_) * h_out_, t_end_)) {
    if (t_out >= t - eps_) {
      record(t_out, N_VGetArrayPointer(ida_.y));
    } else {
      check_flag(IDAGetDky(ida_.mem, t_out, 0, ida_.yout), "IDAGetDky");
      record(t_out, N_VGetArrayPointer(ida_.yout));
    }
    ++k_out_;
    if (options_.stop_when && options_.stop_when(last_full_row())) {
      stopped_at_ = t;
      return true;
    }
    if (t_out >= t_end_) break;
  }
  return false;
}

void RmsRun::handle_roots(double t) {
  check_flag(IDAGetRootInfo(ida_.mem, found_.data()), "IDAGetRootInfo");
  const RootOutcome out = model_.on_roots(t, N_VGetArrayPointer(ida_.y), found_.data());
  add_event(t, out.what);
  // Guard against chattering between two modes at one instant.
  if (std::fabs(t - last_event_t_) < 1e-9) {
    if (++events_here_ > 100)
      fail(t, model_.devices().converters.empty()
                  ? "event chattering: a device's discrete logic switches back and forth "
                    "without time advancing"
                  : "event chattering: the LVRT logic switches back and forth without time "
                    "advancing");
  } else {
    events_here_ = 0;
  }
  last_event_t_ = t;
  // IDA restarts at every root: its BDF history is not smooth across the instant. After a
  // limiter kink (a jump in a derivative only) it restarts with the step it last used rather
  // than its cautious first-step estimate (fewer steps, same accuracy: the error test still
  // applies); after a discrete action with its own estimate, once the modes are consistent with
  // the state again.
  if (t < t_end_ - eps_) {
    double h_kink = 0.0;
    if (!out.discrete) IDAGetLastStep(ida_.mem, &h_kink);
    restart(t, h_kink, out.discrete ? Restart::kDiscrete : Restart::kKink, false);
  }
}

SimulationResult RmsRun::finish(std::chrono::steady_clock::time_point wall_start) {
  res_.steps = total_steps();

  res_.summary = summarize_with_event_rows(s_, devices_, layout_, res_.series, event_rows_);
  res_.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  res_.summary["engine"] = "rms";
  if (stopped_at_) res_.summary["stopped_early_s"] = *stopped_at_;
  if (sequence_channels_)
    if (const auto notes = sequence_channels_->notes(); !notes.empty())
      res_.summary["notes"] = notes;
  res_.summary["steps"] = res_.steps;
  return std::move(res_);
}

void RmsRun::restart(double t, double h0, Restart why, bool cleared) {
  jacobian_->invalidate();  // the modes or the topology may have changed the partials
  long nst = 0;
  IDAGetNumSteps(ida_.mem, &nst);
  steps_ += nst;
  double* py = N_VGetArrayPointer(ida_.y);
  y_.assign(py, py + n_);
  model_.make_consistent(t, y_, yp_);
  if (cleared) add_event(t, model_.on_fault_cleared(t));
  if (why != Restart::kKink) add_event(t, model_.settle(t, y_, yp_));
  std::copy(y_.begin(), y_.end(), py);
  std::copy(yp_.begin(), yp_.end(), N_VGetArrayPointer(ida_.yp));
  check_flag(IDAReInit(ida_.mem, t, ida_.y, ida_.yp), "IDAReInit");
  check_flag(IDASetInitStep(ida_.mem, h0), "IDASetInitStep");
  record(t, py);
  event_rows_.push_back(std::move(res_.series.rows.back()));
  res_.series.rows.pop_back();
}

// A row of every column at t from the state y, into the series (the kept columns).
void RmsRun::record(double t, const double* y) {
  TimeSeries& ts = res_.series;
  try {
    // Every column is kept: the row itself goes into the series; else it is computed in
    // full_row_ (what stop_when reads) and its kept columns go in.
    std::vector<double> kept;
    std::vector<double>& row = layout_.records_all() ? kept : full_row_;
    row.resize(layout_.size());
    row[0] = t;
    for (std::size_t i = 0; i < devices_.all.size(); ++i)
      devices_.all[i]->rms_outputs(t, model_.device_voltage(i, y), y + model_.device_offset(i),
                                   row.data() + layout_.device_column(i));
    layout_.fill_unprefixed(row);
    if (bus_channels_) bus_channels_->fill(model_, t, y, row);
    if (sequence_channels_) sequence_channels_->fill(model_, t, y, row);
    ts.rows.push_back(layout_.records_all() ? std::move(kept) : layout_.gather(full_row_));
  } catch (const std::bad_alloc&) {
    throw_out_of_memory(t, ts, "the time series");
  }
}

long RmsRun::total_steps() const {
  long nst = 0;
  IDAGetNumSteps(ida_.mem, &nst);
  return steps_ + nst;
}

void RmsRun::fail(double at, const std::string& why, NumericalError::Kind kind) const {
  throw NumericalError(at, model_.describe(N_VGetArrayPointer(ida_.y)),
                       fmt::format("the RMS solver failed: {}; last event: {}", why,
                                   res_.events.empty() ? "none" : res_.events.back()),
                       kind);
}

}  // namespace

// The algorithm: from the settled steady state, IDA steps to t_end; the time events (faults
// applied, cleared) and the guards' roots restart it from consistent values; the output rows
// come from its interpolant within each step.
SimulationResult simulate_rms(const Scenario& scenario, const RmsOptions& options) {
  require_one_unbalanced_fault_at_a_time(scenario);
  const auto wall_start = std::chrono::steady_clock::now();
  std::optional<Scenario> initialized;
  RmsRun run(dynamic_scenario(scenario, initialized, "simulate"), options);
  run.start();
  run.set_up_took(std::chrono::steady_clock::now() - wall_start);
  while (run.before_end()) {
    run.apply_time_events();
    const auto [t, at_root] = run.step();
    if (run.record_outputs_up_to(t)) break;  // stop_when: the outcome is known
    if (at_root) run.handle_roots(t);
  }
  return run.finish(wall_start);
}

}  // namespace ibrsim
