#include "emt/emt_engine.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <new>
#include <optional>
#include <tuple>

#include <fmt/format.h>

#include "core/error.h"
#include "emt/emt_network.h"
#include "emt/sequence_meter.h"
#include "network/emt_circuit.h"
#include "network/thevenin.h"
#include "network/three_phase.h"
#include "sim/outputs.h"
#include "sim/ports.h"
#include "sim/power_flow_init.h"
#include "sim/steady_state.h"

namespace ibrsim {

namespace {

// The network seen from a bus in every topology of the run (pre-fault, each fault applied, after
// each fault's clearing), with the devices open; a topology the reduction refuses is left out.
std::vector<TopologyView> topology_views(const Scenario& s, std::size_t bus) {
  std::vector<TopologyView> out;
  auto add = [&](const Network& net, const std::vector<Shunt>& extra, bool faulted) {
    try {
      out.push_back({thevenin_at(net, bus, extra), faulted});
    } catch (const InputError&) {
    }
  };
  add(s.network, {}, false);
  for (const auto& f : s.faults) {
    // An unbalanced fault's positive-sequence shunt needs the sequence networks (issue #26): its
    // faulted view is the pre-fault network, whose Thevenin impedance bounds the faulted one from
    // above (a shunt only lowers it), with the faulted topology's slope of the converter's law.
    // An open conductor's is the branch open (its series Z_s1 lies between none and infinity).
    if (f.open_conductor())
      add(without_branches(s.network, {f.branch}), {}, true);
    else
      add(s.network, f.balanced() ? std::vector<Shunt>{f.as_shunt()} : std::vector<Shunt>{}, true);
    if (!f.trip_branches.empty()) add(s.network_after(f), {}, false);
  }
  return out;
}

// A step beyond a limit is refused; within a factor two of it, a warning (the measured errors
// at the limits are a degree or two and a few per cent, docs/MODEL.md §7).
void check_step(const Scenario& s, double h, const std::vector<EmtStepLimit>& limits,
                const std::string& what, std::vector<std::string>& warnings) {
  for (const EmtStepLimit& lim : limits) {
    if (h > lim.max_step_s)
      throw InputError(s.where("simulation.step_s"), "simulation.step_s",
                       fmt::format("the EMT step {:.3g} s is too coarse for {}: {}; use at most "
                                   "{:.3g} s",
                                   h, what, lim.reason, lim.max_step_s));
    if (h > 0.5 * lim.max_step_s)
      warnings.push_back(fmt::format(
          "the EMT step {:.3g} s is within a factor two of its limit {:.3g} s for {} ({}): "
          "expect errors of a degree or two",
          h, lim.max_step_s, what, lim.reason));
  }
}

// One-cycle moving averages (what a PSCAD rms or PQ meter with a one-cycle window shows), so
// that the fundamental-frequency ripple of DC offsets after a switching does not count as a peak.
// Every meter takes a sample each step with the same dt, so they share one ring of dt and the
// window's extent; their samples are stored step by step side by side (row k: every meter's
// sample of step k), and a step writes one row and reads the oldest: two sequential streams.
// (One ring per meter read its sample of a cycle ago from 162 places a step in case118, a cache
// miss each, a twelfth of the step.) Grown when a cycle holds more samples (short steps).
// Each meter's sum is added to and subtracted from in the same order as with its own ring.
class Meters {
 public:
  explicit Meters(std::size_t meters) : n_(meters), sum_(meters, 0.0) {}
  // Adds the sample row[cols[m]] of every meter m and, when `write`, writes its average there
  // (the averages are read only at the output rows; the sums are kept every step).
  void add(double dt, std::vector<double>& row, const std::vector<std::size_t>& cols, double period,
           bool write = true) {
    if (n_ == 0) return;
    if (count_ == cap_) grow();
    std::size_t tail = head_ + count_;
    if (tail >= cap_) tail -= cap_;
    dt_[tail] = dt;
    double* __restrict slot = &val_[tail * n_];
    double* __restrict sum = sum_.data();
    for (std::size_t m = 0; m < n_; ++m) {
      const double v = row[cols[m]];
      slot[m] = v;
      sum[m] += dt * v;
    }
    ++count_;
    span_ += dt;
    while (count_ > 1 && span_ - dt_[head_] >= period - 1e-12) {
      const double d = dt_[head_];
      const double* __restrict old = &val_[head_ * n_];
      for (std::size_t m = 0; m < n_; ++m) sum[m] -= d * old[m];
      span_ -= d;
      if (++head_ == cap_) head_ = 0;
      --count_;
    }
    if (!write) return;
    for (std::size_t m = 0; m < n_; ++m) row[cols[m]] = span_ > 0.0 ? sum[m] / span_ : slot[m];
  }

 private:
  void grow() {
    const std::size_t cap = std::max<std::size_t>(64, 2 * cap_);
    std::vector<double> dt(cap), val(cap * n_);
    for (std::size_t k = 0; k < count_; ++k) {
      std::size_t from = head_ + k;
      if (from >= cap_) from -= cap_;
      dt[k] = dt_[from];
      std::copy_n(&val_[from * n_], n_, &val[k * n_]);
    }
    dt_ = std::move(dt);
    val_ = std::move(val);
    cap_ = cap;
    head_ = 0;
  }
  std::size_t n_;
  std::vector<double> dt_, val_, sum_;
  std::size_t cap_ = 0, head_ = 0, count_ = 0;
  double span_ = 0.0;
};

std::string event_text(double t, const std::string& what) {
  return fmt::format("t = {:.6f} s: {}", t, what);
}
// Appends a device's report of what it did to `what` ("name: text; ...").
void note(std::string& what, const Device& d, const std::string& text) {
  if (!text.empty()) what += (what.empty() ? "" : "; ") + d.name() + ": " + text;
}

// The checks of the run's step that need no device (its count, the output step, the
// fundamental); returns the warnings.
std::vector<std::string> check_run_step(const Scenario& s) {
  const SimulationParams& sim = s.simulation;
  const double w0 = s.base.omega0_rad_s(), h = sim.step_s;
  // A run of more steps than any EMT study needs is refused (an RMS run of the same scenario is
  // not: the limit is this engine's).
  if (sim.t_end_s / h > kMaxEmtSteps)
    throw InputError(s.where("simulation.t_end_s"), "simulation.t_end_s",
                     fmt::format("{:.3g} EMT steps of {} s: expected at most {:.0e} (shorten "
                                 "t_end_s or lengthen step_s)",
                                 sim.t_end_s / h, h, kMaxEmtSteps));
  // The output rows interpolate between steps: a step longer than the output step is refused here,
  // where the engine that uses step_s starts (the reader cannot know the engine).
  if (h > sim.output_step_s)
    throw InputError(s.where("simulation.step_s"), "simulation.step_s",
                     fmt::format("the EMT step {} s is longer than simulation.output_step_s = {} "
                                 "s: expected at most the output step",
                                 h, sim.output_step_s));
  std::vector<std::string> warnings;
  // The fundamental: at least about 60 steps per cycle (ω0·h ≤ 0.1).
  check_step(s, h, {{0.1 / w0, "the fundamental frequency (ω0·h ≤ 0.1)"}}, "the network", warnings);
  return warnings;
}

// One run of the EMT engine: the devices at their operating point, the circuit of the network
// and the devices, the switchings to come, the meters and the series. simulate_emt is its loop.
// Not copyable: the devices' attachments point into the circuit.
class EmtRun {
 public:
  EmtRun(const Scenario& s, const EmtOptions& options);
  EmtRun(const EmtRun&) = delete;
  EmtRun& operator=(const EmtRun&) = delete;

  // The start: measurements, the modes consistent with them, the first row, the switchings due
  // at t = 0.
  void start();
  bool before_end() const { return circuit_.t() < sim_.t_end_s - eps_ && !stopped_at_; }
  // One step: to the next grid instant, or shortened onto a switching or a predicted current
  // zero; then the switches that open or close there, and the damping after them.
  void step();
  SimulationResult finish(std::chrono::steady_clock::time_point wall_start);

 private:
  // The devices checked against the step and attached to the circuit; the circuit initialised.
  void attach_devices();
  // The series' columns, the waveforms' and the memory they will take.
  void set_up_outputs();
  // The faults' switching instants, in order.
  void schedule_switchings();

  // Before a step to t_next: the grid sources' voltages, the devices' sources or injections.
  void before_step(double t_next);
  // A circuit step to t_next of length dt and everything after it: the devices' measurements,
  // guards and states, the output rows, the switch currents remembered.
  void advance(double t_next, double dt, Integration rule);
  void control(double dt);
  void evaluate_guards(std::vector<std::vector<double>>& g);
  // The level check of every device until nothing changes; returns what changed.
  std::string settle();
  // Sign check of every guard over the last step: the actions of those that crossed in their
  // direction (kinks have none here), then the level check.
  void check_guards();
  // The output row of the present state; the metered channels as one-cycle averages.
  void fill_row(double dt);
  // The sequence channels of the row (a scenario with an unbalanced fault): every device's
  // sequence voltages and currents from the one-cycle DFT of its bus voltages and its phase
  // currents, its largest phase current's one-cycle rms.
  // `full`: the channels written (else the meters only take the step's samples).
  void fill_sequences(bool full);
  // seq_out_ from the meters' present reading.
  void fortescue_channels();
  // Output rows at the multiples of output_step_s passed by the last step.
  void emit();
  // A diverged or non-finite state ends the run: the EMT engine never reports garbage.
  void check_state();

  // Fault f's instantaneous current from the network into the fault in phase k.
  double fault_current(std::size_t f, int k) const {
    const int el = net_.phase_switch[f][k];
    return el < 0 ? 0.0 : net_.phase_sign[f][k] * circuit_.current(el);
  }
  void remember_currents();
  // The predicted instant of the next zero of a switch's current, or +inf.
  double predicted_zero(int el) const;
  // Opens the switches whose current has crossed zero (or sits at one); returns whether any did.
  bool open_at_zeros(int landed);
  // A fault's last phase has opened: its interruption, and the devices told of the clearing.
  void fault_interrupted(std::size_t f);
  // An open conductor's poles: opening at the start (each at its current's zero, or instant),
  // reclosing at the clearing instant, when its trips (if any) start to open.
  void switch_open_conductor(std::size_t f, bool apply);
  // The switchings due at the circuit's time: faults applied, clearing commands.
  bool switch_now();
  // Critical damping adjustment: two backward-Euler half steps after a switching.
  void damp();

  const Scenario& s_;
  const SimulationParams& sim_;
  const EmtOptions& options_;
  const double w0_, h_;
  // Instants closer than eps are one (1e-12 s at the default 20 µs): a tolerance relative to the
  // step, so that a 0.1 µs run's rounding residues are below it and its steps above it.
  const double eps_;
  std::vector<std::string> warnings_;
  DeviceSet devices_;
  const OutputLayout layout_;
  PortNetwork ports_;
  EmtCircuit circuit_;
  EmtNetwork net_;
  SimulationResult res_;
  const Device* wave_dev_ = nullptr;

  // Guards: the values after the last step (or the last action), per device.
  std::vector<std::vector<double>> g_prev_, g_now_;

  const double period_;
  std::vector<double> row_now_, row_prev_;
  std::vector<std::size_t> metered_;  // the devices' metered columns (the unprefixed are copies)
  std::optional<Meters> meters_;
  // The sequence channels' meters (SequenceMeter: 128 samples a cycle) and each device's current
  // base (S_c/S_b for a converter, 1 for the system base).
  std::vector<double> seq_base_;
  std::optional<SequenceMeter> seq_meter_;
  // The sequence channels (kSequenceChannels a device) of the reading after seq_samples_
  // samples: the rows between two samples read the same.
  std::vector<double> seq_out_;
  long seq_samples_ = -1;
  void prime_sequence_meters();
  long k_out_ = 0;  // the next output instant: k_out_·output_step_s

  struct Switching {
    double t;
    std::size_t fault;
    bool close;
  };
  std::vector<Switching> sw_;
  std::size_t next_sw_ = 0;
  long steps_ = 0;
  long since_check_ = 0;  // steps since the last check_state
  std::optional<double> stopped_at_;

  // Opening switches (a cleared fault's, the breakers it trips) interrupt at their current's
  // next zero, as a fault arc and a breaker do (PSCAD's faults and breakers by default): opening
  // an inductive current at an instant would force L·di/dt spikes no real circuit shows. The
  // step is shortened to land on each predicted zero (linear in the last two samples).
  struct Opening {
    int el;
    std::size_t fault;
    double t_cmd;
    bool instant;           // fault.NAME.emt_interruption = "instant"
    bool applying = false;  // an open conductor's poles opening at its start
  };
  std::vector<Opening> opening_;
  std::vector<double> interrupted_;
  std::vector<std::array<double, 3>> fault_i_;  // for on_step
  std::vector<int> watched_;                    // every fault switch and breaker
  // The switch currents of the last two steps (by element).
  std::vector<double> i_last_, i_before_;
  double t_last_ = 0.0, t_before_ = -1.0;
  // A cycle without a current zero (a fault current's DC offset): open anyway, and say so.
  const double max_wait_s_;
  // The step grid is counted, not summed: k_grid is the last grid instant k·h reached (within
  // eps), and a step onto the grid ends exactly at (k_grid + 1)·h. Repeated additions t + h drift
  // from the grid by rounding (by more than a 0.1 µs step's tolerance within 10^5 steps), and a
  // step back onto a grid instant computed from the drifted time could fall below eps and never
  // be taken: the run stood still.
  long k_grid_ = 0;
};

EmtRun::EmtRun(const Scenario& s, const EmtOptions& options)
    : s_(s),
      sim_(s.simulation),
      options_(options),
      w0_(s.base.omega0_rad_s()),
      h_(sim_.step_s),
      eps_(5e-8 * h_),
      warnings_(check_run_step(s)),
      devices_(make_devices(s)),
      layout_(s, devices_, options.converter, /*sequence_channels=*/true),
      ports_(s, devices_.buses()),
      circuit_(network_nodes(s)),
      period_(1.0 / s.base.f_hz),
      interrupted_(s.faults.size(), std::numeric_limits<double>::quiet_NaN()),
      fault_i_(s.faults.size(), std::array<double, 3>{}),
      max_wait_s_(10.0 / s.base.f_hz) {
  solve_steady_state(devices_, ports_);  // fixes every device's operating point
  const Eigen::VectorXcd v0 = network_phasors(s_, devices_);
  net_ = build_network(s_, v0, w0_, circuit_);
  // A grounded fault on an island without ground in the zero sequence draws (next to) nothing:
  // said in the notes, as the RMS engine does.
  const DeviceSequenceShunts seq = device_sequence_shunts(devices_, s_.network.buses.size());
  for (std::size_t f = 0; f < s_.faults.size(); ++f)
    if (zero_sequence_open(s_, f, seq)) net_.notes.push_back(no_zero_sequence_path_note(s_, f));
  attach_devices();
  set_up_outputs();
  for (auto& g : net_.grid_sources) g.frame.reset(w0_, h_, 0.0, 0.0);
  schedule_switchings();
  i_last_.assign(static_cast<std::size_t>(circuit_.num_elements()), 0.0);
  i_before_.assign(i_last_.size(), 0.0);
  for (const auto& f : net_.fault_switch) watched_.insert(watched_.end(), f.begin(), f.end());
  for (const auto& b : net_.breaker_switch) watched_.insert(watched_.end(), b.begin(), b.end());
}

void EmtRun::attach_devices() {
  std::vector<EmtAttachment> attach(devices_.all.size());
  for (std::size_t i = 0; i < devices_.all.size(); ++i) {
    EmtAttachment& a = attach[i];
    Device& d = *devices_.all[i];
    a.circuit = &circuit_;
    for (int k = 0; k < 3; ++k) a.node[k] = bus_node(d.bus(), k);
    a.omega0_rad_s = w0_;
    a.step_s = h_;
    a.s_base_mva = s_.base.s_base_mva;
    a.topologies = topology_views(s_, d.bus());
    a.unbalanced = std::any_of(s_.faults.begin(), s_.faults.end(),
                               [](const FaultParams& f) { return !f.balanced(); });
    try {
      d.emt_validate(a);
    } catch (const InputError& e) {
      // A device knows the key it refuses; the scenario knows where that key was written.
      if (!e.where().file.empty() || !e.where().override_text.empty()) throw;
      throw InputError(s_.where(e.key()), e.key(), e.message());
    }
    std::vector<EmtStepLimit> limits = d.emt_step_limits(a);
    check_step(s_, h_, limits, fmt::format("{} '{}'", d.kind(), d.name()), warnings_);
  }
  for (std::size_t i = 0; i < devices_.all.size(); ++i) devices_.all[i]->emt_attach(attach[i]);
  circuit_.initialize(0.0, net_.v_init);
}

void EmtRun::set_up_outputs() {
  res_.warnings = warnings_;
  res_.engine = "emt";
  res_.converter = layout_.selected_name();
  TimeSeries& ts = res_.series;
  ts.columns = layout_.recorded_names();
  res_.written_columns = layout_.written();
  // The waveforms are the selected converter's terminal.
  if (options_.waveforms && layout_.selected() == OutputLayout::kNone)
    throw InputError({}, "--waveforms",
                     "the waveforms are recorded at a converter's terminal, and the scenario "
                     "has no converter");
  wave_dev_ =
      layout_.selected() == OutputLayout::kNone ? nullptr : devices_.converters[layout_.selected()];
  if (options_.waveforms)
    res_.waveforms.columns = {"t_s", "v_a_pu", "v_b_pu", "v_c_pu", "i_a_pu", "i_b_pu", "i_c_pu"};
  // Every step makes a waveform row (and the steps shortened onto the breakers' current zeros).
  const std::uint64_t waveform_rows =
      options_.waveforms
          ? static_cast<std::uint64_t>(std::ceil(sim_.t_end_s / h_)) + 16 * s_.faults.size() + 16
          : 0;
  reserve_series(s_, ts, waveform_rows, options_.waveforms ? &res_.waveforms : nullptr);

  g_prev_.resize(devices_.all.size());
  g_now_.resize(devices_.all.size());
  for (std::size_t i = 0; i < devices_.all.size(); ++i) {
    g_prev_[i].resize(devices_.all[i]->guards().size());
    g_now_[i].resize(devices_.all[i]->guards().size());
  }
  row_now_.resize(layout_.size());
  // Without devices there is no unprefixed block, and the fault channels may still be metered.
  const std::size_t seq_begin =
      layout_.has_sequence_channels() ? layout_.sequence_column(0) : layout_.size();
  const std::size_t seq_end =
      seq_begin +
      (layout_.has_sequence_channels() ? OutputLayout::kSequenceChannels * devices_.all.size() : 0);
  for (std::size_t c = devices_.all.empty() ? 1 : layout_.device_column(0); c < layout_.size(); ++c)
    if (layout_.metered(c) && (c < seq_begin || c >= seq_end)) metered_.push_back(c);
  meters_.emplace(metered_.size());
  if (layout_.has_sequence_channels()) {
    seq_meter_.emplace(devices_.all.size(), period_);
    seq_out_.assign(OutputLayout::kSequenceChannels * devices_.all.size(), 0.0);
    seq_base_.assign(devices_.all.size(), 1.0);
    for (std::size_t i = 0; i < devices_.all.size(); ++i)
      for (const GflConverter* c : devices_.converters)
        if (c == devices_.all[i].get()) seq_base_[i] = c->params().s_mva / s_.base.s_base_mva;
    prime_sequence_meters();
  }
}

// The sequence meters' last cycle before t = 0: the steady state's sinusoids (the network's
// phasors, the devices' operating currents), so that the one-cycle DFT holds the pre-fault
// sequences from the first sample instead of a partial cycle's (a U2 of 1 pu at t = 0).
void EmtRun::prime_sequence_meters() {
  const Eigen::VectorXcd v0 = network_phasors(s_, devices_);
  seq_meter_->prime([&](double t, double* x) {
    for (std::size_t i = 0; i < devices_.all.size(); ++i, x += SequenceMeter::kValues) {
      const Device& d = *devices_.all[i];
      const Complex v = v0(static_cast<Eigen::Index>(d.bus())), cur = d.operating_injection();
      for (int k = 0; k < 3; ++k) {
        x[k] = phase_value(v, w0_ * t, k);
        x[3 + k] = phase_value(cur, w0_ * t, k);
      }
    }
  });
}

void EmtRun::schedule_switchings() {
  for (std::size_t f = 0; f < s_.faults.size(); ++f) {
    sw_.push_back({s_.faults[f].start_s, f, true});
    if (s_.faults[f].clearing_s() < sim_.t_end_s)
      sw_.push_back({s_.faults[f].clearing_s(), f, false});
  }
  std::stable_sort(sw_.begin(), sw_.end(), [](const auto& a, const auto& b) { return a.t < b.t; });
}

void EmtRun::evaluate_guards(std::vector<std::vector<double>>& g) {
  const double t = circuit_.t();
  for (std::size_t i = 0; i < devices_.all.size(); ++i)
    if (!g[i].empty()) devices_.all[i]->emt_guards(t, g[i].data());
}

std::string EmtRun::settle() {
  std::string what;
  const double t = circuit_.t();
  for (int iter = 0; iter < 10; ++iter) {
    bool changed = false;
    for (auto& d : devices_.all) {
      const std::string w = d->emt_settle(t);
      if (w.empty()) continue;
      changed = true;
      note(what, *d, w);
    }
    if (!changed) break;
  }
  return what;
}

void EmtRun::check_guards() {
  const double t = circuit_.t();
  evaluate_guards(g_now_);
  std::string what;
  bool fired = false;
  for (std::size_t i = 0; i < devices_.all.size(); ++i) {
    Device& d = *devices_.all[i];
    const auto& info = d.guards();
    for (std::size_t k = 0; k < info.size(); ++k) {
      if (info[k].kink) continue;
      const double a = g_prev_[i][k], b = g_now_[i][k];
      const bool falling = a > 0.0 && b <= 0.0, rising = a < 0.0 && b >= 0.0;
      const GuardDirection dir = info[k].direction;
      if ((falling && dir != GuardDirection::kRising) ||
          (rising && dir != GuardDirection::kFalling)) {
        fired = true;
        note(what, d, d.fire(static_cast<int>(k), rising ? 1 : -1, t));
      }
    }
  }
  if (fired) {
    const std::string more = settle();
    if (!more.empty()) what += (what.empty() ? "" : "; ") + more;
    evaluate_guards(g_prev_);
  } else {
    std::swap(g_prev_, g_now_);
  }
  if (!what.empty()) res_.events.push_back(event_text(t, what));
}

// Every step feeds the meters; the full row is needed only at the steps around an output
// instant (the emitted rows interpolate between two consecutive steps).
void EmtRun::fill_row(double dt) {
  const double t = circuit_.t();
  const double t_next_out = static_cast<double>(k_out_) * sim_.output_step_s;
  const bool full = t_next_out <= t + h_ * (1.0 + 1e-9);
  row_now_[0] = t;
  for (std::size_t i = 0; i < devices_.all.size(); ++i)
    devices_.all[i]->emt_outputs(t, row_now_.data() + layout_.device_column(i), !full);
  // The bus channels: the space vector of the bus's phase voltages, (2/3)(v_a + a·v_b +
  // a²·v_c), turned back by ω0·t: the phasor itself in a balanced state.
  const Complex back = layout_.buses().empty() ? Complex(1.0) : unit_phasor(-w0_ * t);
  for (std::size_t k = 0; k < layout_.buses().size(); ++k) {
    Complex vs = 0.0;
    for (int ph = 0; ph < 3; ++ph)
      vs += circuit_.voltage(bus_node(layout_.buses()[k], ph)) * std::conj(kPhaseShift[ph]);
    const Complex v = (2.0 / 3.0) * vs * back;
    row_now_[layout_.bus_column(k)] = std::abs(v);
    if (full) row_now_[layout_.bus_column(k) + 1] = rad_to_deg(std::arg(v));  // not metered
  }
  // The fault channels: one-cycle rms of each phase current, √(2·mean(i²)) (a sinusoid of
  // amplitude I is the rms phasor I here), on the system base.
  if (layout_.has_fault_channels())
    for (std::size_t f = 0; f < s_.faults.size(); ++f)
      for (int k = 0; k < 3 && layout_.has_fault_column(f); ++k) {
        const double i = fault_current(f, k);
        row_now_[layout_.fault_column(f) + k] = 2.0 * i * i;
      }
  meters_->add(dt, row_now_, metered_, period_, full);
  if (layout_.has_fault_channels() && full)
    for (std::size_t f = 0; f < s_.faults.size(); ++f)
      for (int k = 0; k < 3 && layout_.has_fault_column(f); ++k) {
        double& x = row_now_[layout_.fault_column(f) + k];
        x = std::sqrt(std::max(x, 0.0));
      }
  if (layout_.has_sequence_channels()) fill_sequences(full);
  if (full) layout_.fill_unprefixed(row_now_);
  if (options_.waveforms) try {
      std::vector<double> w(7, 0.0);
      w[0] = t;
      for (int k = 0; k < 3; ++k) w[1 + k] = circuit_.voltage(bus_node(wave_dev_->bus(), k));
      wave_dev_->emt_bus_currents(w.data() + 4);
      res_.waveforms.rows.push_back(std::move(w));
    } catch (const std::bad_alloc&) {
      throw_out_of_memory(t, res_.waveforms, "the waveforms");
    }
}

void EmtRun::fill_sequences(bool full) {
  const std::size_t n = devices_.all.size();
  const double t = circuit_.t();
  // The meters sample 128 times a cycle: a step's values only when a sample may need them.
  if (seq_meter_->wants(t, 2.0 * h_)) {
    double* in = seq_meter_->input(t);
    for (std::size_t i = 0; i < n; ++i) {
      const Device& d = *devices_.all[i];
      double* x = in + SequenceMeter::kValues * i;
      for (int k = 0; k < 3; ++k) x[k] = circuit_.voltage(bus_node(d.bus(), k));
      x[3] = x[4] = x[5] = 0.0;
      d.emt_bus_currents(x + 3);  // a device without currents gives zeros
    }
    seq_meter_->step(t);
  }
  if (!full) return;
  if (seq_samples_ != seq_meter_->samples()) {
    seq_samples_ = seq_meter_->samples();
    fortescue_channels();
  }
  for (std::size_t i = 0; i < n; ++i)
    std::copy_n(&seq_out_[OutputLayout::kSequenceChannels * i], OutputLayout::kSequenceChannels,
                row_now_.data() + layout_.sequence_column(i));
}

void EmtRun::fortescue_channels() {
  // Fortescue, amplitude-invariant (SPEC.md §2b), on the fundamentals.
  const Complex a = unit_phasor(kTwoPiThird), a2 = std::conj(a);
  for (std::size_t i = 0; i < devices_.all.size(); ++i) {
    const SequenceMeter::Reading m = seq_meter_->reading(i);
    const Complex* v = m.v;
    const Complex* c = m.i;
    const double peak = std::max({m.i_rms[0], m.i_rms[1], m.i_rms[2]});
    double* out = &seq_out_[OutputLayout::kSequenceChannels * i];
    out[0] = std::abs(v[0] + a * v[1] + a2 * v[2]) / 3.0;
    out[1] = std::abs(v[0] + a2 * v[1] + a * v[2]) / 3.0;
    out[2] = std::abs(v[0] + v[1] + v[2]) / 3.0;
    out[3] = std::abs(c[0] + a * c[1] + a2 * c[2]) / 3.0 / seq_base_[i];
    const Complex v2 = (v[0] + a2 * v[1] + a * v[2]) / 3.0,
                  i2 = (c[0] + a2 * c[1] + a * c[2]) / 3.0;
    out[4] = std::abs(i2) / seq_base_[i];
    out[5] = peak / seq_base_[i];
    out[6] = sequence_lead_deg(i2, v2);
  }
}

void EmtRun::check_state() {
  const double t = circuit_.t();
  for (int nd = 0; nd < circuit_.nodes(); ++nd) {
    const double v = circuit_.voltage(nd);
    if (!(std::fabs(v) <= 1e3))  // also NaN
      throw NumericalError(t, fmt::format("node {} voltage {:.4g} pu", nd, v),
                           "the EMT solution diverged", NumericalError::Kind::kDiverged);
  }
  for (const auto& d : devices_.all)
    if (const std::string bad = d->emt_check(); !bad.empty())
      throw NumericalError(t, bad + "; " + d->emt_describe(), "the EMT solution diverged",
                           NumericalError::Kind::kDiverged);
}

// After each step: measurements, the discrete logic, every other state, the output row.
// Checked every few steps: a state that has diverged stays so, and the run ends within them.
void EmtRun::control(double dt) {
  for (auto& d : devices_.all) d->emt_measure(dt);
  check_guards();
  for (auto& d : devices_.all) d->emt_advance(dt);
  if (++since_check_ >= 8 || circuit_.t() >= sim_.t_end_s - eps_) {
    check_state();
    since_check_ = 0;
  }
  fill_row(dt);
}

void EmtRun::before_step(double t_next) {
  for (auto& g : net_.grid_sources) {
    double e_abc[3];
    phase_values_rot(g.u, g.frame.advance(t_next, 0.0), e_abc);
    if (g.coupled >= 0) {
      circuit_.set_coupled_source_voltages(g.coupled, {e_abc[0], e_abc[1], e_abc[2]});
      continue;
    }
    for (int k = 0; k < 3; ++k) circuit_.set_source_voltage(g.el[k], e_abc[k]);
  }
  for (auto& d : devices_.all) d->emt_before_step(t_next);
}

void EmtRun::advance(double t_next, double dt, Integration rule) {
  before_step(t_next);
  circuit_.step_to(t_next, dt, rule);
  ++steps_;
  control(dt);
  emit();
  remember_currents();
  if (options_.on_step) {
    for (std::size_t f = 0; f < fault_i_.size(); ++f)
      for (int k = 0; k < 3; ++k) fault_i_[f][k] = fault_current(f, k);
    options_.on_step(circuit_.t(), fault_i_);
  }
}

void EmtRun::emit() {
  // Output rows at the multiples of output_step_s passed by this step, interpolated linearly
  // (mode flags are not interpolated).
  const auto n_cols = layout_.size();
  TimeSeries& ts = res_.series;
  while (true) {
    const double t_out = static_cast<double>(k_out_) * sim_.output_step_s;
    if (t_out > row_now_[0] + eps_ || t_out > sim_.t_end_s + eps_) break;
    try {
      std::vector<double> r = row_now_;
      if (!row_prev_.empty() && row_now_[0] > row_prev_[0]) {
        const double a = (t_out - row_prev_[0]) / (row_now_[0] - row_prev_[0]);
        for (std::size_t i = 1; i < n_cols; ++i)
          if (!layout_.discrete(i)) r[i] = row_prev_[i] + a * (row_now_[i] - row_prev_[i]);
      }
      r[0] = t_out;
      if (options_.stop_when && !stopped_at_ && options_.stop_when(r)) stopped_at_ = t_out;
      ts.rows.push_back(layout_.records_all() ? std::move(r) : layout_.gather(r));
    } catch (const std::bad_alloc&) {
      throw_out_of_memory(t_out, ts, "the time series");
    }
    ++k_out_;
  }
  // The next fill_row rewrites every column of row_now.
  if (row_prev_.size() != row_now_.size()) row_prev_.resize(row_now_.size());
  std::swap(row_prev_, row_now_);
}

void EmtRun::remember_currents() {
  for (int el : watched_) {
    i_before_[el] = i_last_[el];
    i_last_[el] = circuit_.current(el);
  }
  t_before_ = t_last_;
  t_last_ = circuit_.t();
}

double EmtRun::predicted_zero(int el) const {
  const double i = circuit_.current(el), t = circuit_.t();
  if (i == 0.0) return t;
  if (!(t > t_before_)) return std::numeric_limits<double>::infinity();
  const double slope = (i - i_before_[el]) / (t - t_before_);
  if (slope == 0.0 || (i > 0.0) == (slope > 0.0)) return std::numeric_limits<double>::infinity();
  return t - i / slope;
}

bool EmtRun::open_at_zeros(int landed) {
  bool any = false;
  for (std::size_t k = 0; k < opening_.size();) {
    const int el = opening_[k].el;
    const double i = circuit_.current(el), ip = i_before_[el];
    const bool crossed = opening_[k].instant || el == landed || i == 0.0 || (i > 0.0) != (ip > 0.0);
    const bool overdue = circuit_.t() - opening_[k].t_cmd > max_wait_s_;
    if (!crossed && !overdue) {
      ++k;
      continue;
    }
    if (overdue)
      res_.warnings.push_back(fmt::format(
          "fault {}: a switch current had no zero for {:.0f} ms after the {} command (DC "
          "offset); opened at t = {:.6f} s with {:.3g} pu",
          s_.faults[opening_[k].fault].name, 1e3 * max_wait_s_,
          opening_[k].applying ? "opening" : "clearing", circuit_.t(), i));
    circuit_.set_switch(el, false);
    const std::size_t f = opening_[k].fault;
    const bool applying = opening_[k].applying;
    opening_.erase(opening_.begin() + static_cast<long>(k));
    any = true;
    if (!applying && std::none_of(opening_.begin(), opening_.end(),
                                  [&](const Opening& o) { return o.fault == f && !o.applying; }))
      fault_interrupted(f);
  }
  return any;
}

void EmtRun::fault_interrupted(std::size_t f) {
  const double t = circuit_.t();
  interrupted_[f] = t;
  res_.events.push_back(event_text(
      t, fmt::format("fault {} interrupted ({})", s_.faults[f].name,
                     s_.faults[f].emt_interrupt_at_current_zero ? "every phase at its current zero"
                                                                : "at the clearing instant")));
  // The devices learn of the clearing when the network is the post-fault one (the phasor
  // engine's clearing instant).
  std::string what;
  for (auto& d : devices_.all) note(what, *d, d->on_fault_cleared(t));
  if (!what.empty()) {
    const std::string more = settle();
    if (!more.empty()) what += "; " + more;
    evaluate_guards(g_prev_);
    res_.events.push_back(event_text(t, what));
  }
}

bool EmtRun::switch_now() {
  bool any = false;
  while (next_sw_ < sw_.size() && sw_[next_sw_].t <= circuit_.t() + eps_) {
    const Switching& e = sw_[next_sw_++];
    const FaultParams& fp = s_.faults[e.fault];
    if (fp.open_conductor()) {
      res_.events.push_back(event_text(circuit_.t(), fault_event_text(s_, fp, e.close)));
      switch_open_conductor(e.fault, e.close);
      any = true;
      continue;
    }
    if (e.close) {
      for (int el : net_.fault_switch[e.fault]) circuit_.set_switch(el, true);
    } else {
      const bool instant = !fp.emt_interrupt_at_current_zero;
      for (int el : net_.fault_switch[e.fault])
        opening_.push_back({el, e.fault, circuit_.t(), instant});
      for (std::size_t b : fp.trip_branches)
        for (int el : net_.breaker_switch[b])
          opening_.push_back({el, e.fault, circuit_.t(), instant});
      any = any || instant;
    }
    res_.events.push_back(event_text(circuit_.t(), fault_event_text(s_, fp, e.close)));
    any = e.close || any;
  }
  if (any) open_at_zeros(-1);  // the instant openings
  return any;
}

void EmtRun::switch_open_conductor(std::size_t f, bool apply) {
  const FaultParams& fp = s_.faults[f];
  const bool instant = !fp.emt_interrupt_at_current_zero;
  if (apply) {
    for (int el : net_.fault_switch[f]) opening_.push_back({el, f, circuit_.t(), instant, true});
    return;
  }
  // Reclosing: every pole at the clearing instant (one still waiting for its zero stays closed).
  opening_.erase(std::remove_if(opening_.begin(), opening_.end(),
                                [&](const Opening& o) { return o.fault == f && o.applying; }),
                 opening_.end());
  for (int el : net_.fault_switch[f]) circuit_.set_switch(el, true);
  for (std::size_t b : fp.trip_branches)
    for (int el : net_.breaker_switch[b]) opening_.push_back({el, f, circuit_.t(), instant});
  if (fp.trip_branches.empty()) fault_interrupted(f);
}

void EmtRun::damp() {
  for (int half = 0; half < 2 && circuit_.t() < sim_.t_end_s - eps_ && !stopped_at_; ++half) {
    advance(circuit_.t() + h_ / 2, h_ / 2, Integration::kBackwardEuler);
    open_at_zeros(-1);
  }
}

void EmtRun::start() {
  for (auto& d : devices_.all) d->emt_measure(0.0);
  if (const std::string what = settle(); !what.empty())
    res_.events.push_back(event_text(0.0, what));
  evaluate_guards(g_prev_);
  for (auto& d : devices_.all) d->emt_advance(0.0);
  fill_row(0.0);
  emit();
  remember_currents();
  if (switch_now()) damp();
}

void EmtRun::step() {
  auto grid_time = [&](long k) { return static_cast<double>(k) * h_; };
  while (grid_time(k_grid_ + 1) <= circuit_.t() + eps_) ++k_grid_;
  const double t = circuit_.t();
  // The step's end: the next grid instant (back onto it after an instant off it: a switching,
  // a current zero), the end of the run, the next switching or a predicted current zero.
  double t_next = std::min(grid_time(k_grid_ + 1), sim_.t_end_s);
  bool at_switching = next_sw_ < sw_.size() && sw_[next_sw_].t <= t_next + eps_;
  if (at_switching) t_next = std::max(t, sw_[next_sw_].t);
  int landing = -1;
  for (const Opening& o : opening_) {
    const double tz = predicted_zero(o.el);
    if (tz < t_next - eps_) {
      t_next = std::max(t, tz);
      landing = o.el;
      at_switching = false;
    }
  }
  // A step of length h up to rounding (onto the grid, or onto a switching within eps of it) is
  // the step h itself: its factorisation, and h for the devices.
  const double dt = std::fabs(t_next - t - h_) <= 1e-6 * h_ ? h_ : t_next - t;
  if (dt > eps_) advance(t_next, dt, Integration::kTrapezoidal);
  const bool opened = !opening_.empty() && open_at_zeros(landing);
  const bool closed = at_switching && switch_now();
  if (opened || closed) damp();
}

SimulationResult EmtRun::finish(std::chrono::steady_clock::time_point wall_start) {
  check_state();
  res_.steps = steps_;
  res_.summary = summarize(s_, devices_, layout_, res_.series, period_, interrupted_);
  res_.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  res_.summary["engine"] = "emt";
  if (stopped_at_) res_.summary["stopped_early_s"] = *stopped_at_;
  res_.summary["emt_fundamental"] =
      "u_pu, p_mw, q_mvar: one-cycle moving averages of the PLL-frame dq quantities; the other "
      "columns: instantaneous PLL-frame values";
  res_.summary["steps"] = res_.steps;
  if (!net_.notes.empty()) res_.summary["notes"] = net_.notes;
  // An unbalanced fault says its type (a balanced one's entry is as it always was).
  for (const FaultParams& f : s_.faults)
    if (!f.balanced() && res_.summary.contains("faults") && res_.summary["faults"].contains(f.name))
      res_.summary["faults"][f.name]["type"] = std::string(f.type_name());
  return std::move(res_);
}

}  // namespace

// The algorithm: from the devices' steady state and the network's phasor solution, fixed steps
// on the counted grid, each shortened to land on a switching or a predicted current zero; after
// every switching two backward-Euler half steps.
SimulationResult simulate_emt(const Scenario& scenario, const EmtOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  std::optional<Scenario> initialized;
  EmtRun run(dynamic_scenario(scenario, initialized, "simulate"), options);
  run.start();
  while (run.before_end()) run.step();
  return run.finish(wall_start);
}

}  // namespace ibrsim
