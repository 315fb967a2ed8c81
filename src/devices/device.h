// The device interface (DESIGN.md "The device interface"). A device — the grid-following
// converter with its DC link, an induction motor — is attached to one bus and declares, in one
// place:
//  - its pre-fault steady state: a few static unknowns (the converter's PLL angle, a motor's
//    slip) with their equations and the current they inject, solved together with the network;
//  - its phasor face: variables (differential or algebraic, names, units), residual rows, the
//    current it injects at its bus, its structural Jacobian pattern, initial values;
//  - its EMT face: what it stamps into the three-phase circuit, what it sets or injects before
//    each step, how it samples the solved step and advances its states;
//  - its discrete logic as guards (a signed function, a direction, an action: Drake's witness
//    functions), located as roots by the RMS engine and sign-checked each step by the EMT engine,
//    and a level check that makes its mode consistent after a jump;
//  - its output channels.
// Engines and the steady state loop over devices: they hold no device equation and no
// device-specific branch. A device object holds the state of one run (its operating point, its
// discrete mode, its EMT states): make a new set per run (sim/device_set.h).
#pragma once

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "core/complex.h"
#include "network/thevenin.h"

namespace ibrsim {

class EmtCircuit;

// One variable of the phasor face.
struct VariableInfo {
  std::string name;   // "delta", "i_d", ...
  std::string unit;   // "rad", "pu", ...
  bool differential;  // false: algebraic (e.g. a lag whose time constant is zero)
};

// One output channel; the engines name it "<device>.<name>" in the time series.
struct ChannelInfo {
  std::string name;  // "delta_deg", "u_pu", ...
  std::string unit;
  // A fundamental-frequency quantity (rms voltage, P, Q): the EMT engine reports it as a
  // one-cycle meter average (what PSCAD's rms and PQ meters show); the phasor engine as is.
  bool metered = false;
  // A mode flag (0/1): never interpolated between samples.
  bool discrete = false;
};

enum class GuardDirection : int { kFalling = -1, kEither = 0, kRising = 1 };

// A witness function of the device's discrete logic. An unarmed guard (one that cannot fire in
// the present mode) returns the constant 1.
struct GuardInfo {
  std::string name;
  GuardDirection direction;
  // A kink: a jump in a derivative only (a limiter), no discrete action. The RMS engine locates
  // it and restarts its integrator there; the EMT engine ignores it.
  bool kink = false;
};

// Columns of a device's phasor-face pattern that stand for its bus voltage (real, imaginary).
inline constexpr int kBusVoltageRe = -2;
inline constexpr int kBusVoltageIm = -1;
// Columns of a negative-sequence source's pattern that stand for its bus's negative-sequence
// voltage (Device::rms_negative_sequence_source).
inline constexpr int kNegativeVoltageRe = -4;
inline constexpr int kNegativeVoltageIm = -3;

// The structural Jacobian pattern of a device's block: every (row, column) of ∂F/∂y + c·∂F/∂y'
// that can be non-zero in some mode (a superset), in the device's own numbering; and the
// variables its injected current depends on (besides its bus voltage, on which it always may).
struct RmsPattern {
  std::vector<std::pair<int, int>> entries;
  std::vector<int> injection;
  // A negative-sequence source: the variables its negative-sequence current depends on.
  std::vector<int> negative_injection;
};

// A device's limit on the EMT step: beyond max_step_s its explicit updates are inaccurate or
// unstable, for the stated reason.
struct EmtStepLimit {
  double max_step_s;
  std::string reason;
};

// The network seen from a device's bus in one topology of the run (the other devices open).
struct TopologyView {
  Thevenin th;
  bool faulted = false;  // a fault applied (else pre-fault or after a clearing)
};

// What the EMT engine gives a device to attach its EMT face.
struct EmtAttachment {
  EmtCircuit* circuit = nullptr;
  int node[3] = {-1, -1, -1};  // the phase nodes a, b, c of the device's bus
  double omega0_rad_s = 0.0;
  double step_s = 0.0;  // the fixed step
  double s_base_mva = 0.0;
  // The network seen from the device's bus in every topology of the run: pre-fault, each fault
  // applied, after each clearing that trips branches.
  std::vector<TopologyView> topologies;
  // The scenario has an unbalanced fault (a device may then model what a balanced run cannot
  // excite: the converter's negative-sequence control, docs/MODEL.md §16).
  bool unbalanced = false;
};

class Device {
 public:
  Device(std::string name, std::size_t bus) : name_(std::move(name)), bus_(bus) {}
  virtual ~Device() = default;
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;

  const std::string& name() const { return name_; }
  std::size_t bus() const { return bus_; }
  // "converter", "motor": the scenario group the device comes from.
  virtual const char* kind() const = 0;

  // ---- Steady state -------------------------------------------------------------------------
  virtual int steady_size() const = 0;
  // Initial values of the static unknowns, from the network seen at the bus with the other
  // devices open; may also propose a bus voltage (returns true and sets *v_guess).
  virtual bool steady_guess(const Thevenin& alone, double* x, Complex* v_guess) const = 0;
  // The static equations at bus voltage v (written to r, steady_size() rows) and the current
  // injected into the bus (system pu).
  virtual Complex steady_equations(Complex v, const double* x, double* r) const = 0;
  // Keeps the unknowns in their domain during the Newton iteration (e.g. a slip in (0, 1]).
  virtual void steady_limit(double* /*x*/) const {}
  // Fixes the solved operating point, the one both dynamic faces start from. Throws
  // NumericalError when it is not a usable one (a motor beyond its pull-out slip).
  virtual void set_operating_point(Complex v, const double* x) = 0;
  // The current injected at the operating point (system pu).
  virtual Complex operating_injection() const = 0;

  // ---- Phasor face --------------------------------------------------------------------------
  virtual const std::vector<VariableInfo>& rms_variables() const = 0;
  int rms_size() const { return static_cast<int>(rms_variables().size()); }
  virtual void rms_initial(double* y) const = 0;
  // Residual rows F(t, y, y') (rms_size() of them) and the injected current (system pu).
  virtual Complex rms_residual(double t, Complex v, const double* y, const double* yp,
                               double* r) const = 0;
  virtual RmsPattern rms_pattern() const = 0;
  virtual void rms_guards(double t, Complex v, const double* y, double* g) const = 0;
  // Makes the discrete mode consistent with the state after a jump (fault applied or cleared,
  // the start of the run) or after a guard fired; returns what changed ("" for nothing).
  virtual std::string rms_settle(double t, Complex v, const double* y) = 0;
  virtual void rms_outputs(double t, Complex v, const double* y, double* out) const = 0;
  virtual std::string rms_describe(Complex v, const double* y) const = 0;
  // As emt_check, for the phasor state y at bus voltage v: "" when it is finite and within
  // physical bounds, else the offending quantity and its value (the RMS engine then stops with a
  // numerical failure). By default no bounds beyond the solver's own.
  virtual std::string rms_check(Complex /*v*/, const double* /*y*/) const { return ""; }

  // The device in the RMS engine's negative- and zero-sequence networks (an unbalanced fault,
  // network/sequence_network.h): its admittance to ground at the operating point (system pu), 0
  // for open. By default open in both: a converter injecting balanced (positive-sequence)
  // currents, an ungrounded winding.
  virtual Complex rms_negative_sequence_admittance() const { return 0.0; }
  virtual Complex rms_zero_sequence_admittance() const { return 0.0; }
  // A device that injects negative-sequence current as a source of its own (a converter with a
  // negative-sequence law): the RMS engine gives it its bus's negative-sequence voltage v2 (an
  // unknown of the engine's negative-sequence rows, rms/negative_sequence_rows.h) and takes the
  // negative-sequence current it injects, *i2 (system pu), a function of y alone. Its pattern
  // names the columns of v2 kNegativeVoltageRe/Im. By default no source: rms_residual, i2 = 0.
  virtual bool rms_negative_sequence_source() const { return false; }
  virtual Complex rms_residual_unbalanced(double t, Complex v, Complex /*v2*/, const double* y,
                                          const double* yp, double* r, Complex* i2) const {
    *i2 = 0.0;
    return rms_residual(t, v, y, yp, r);
  }

  // ---- EMT face -----------------------------------------------------------------------------
  // Refuses (InputError naming the key) a setting this face cannot represent.
  virtual void emt_validate(const EmtAttachment& /*a*/) const {}
  virtual std::vector<EmtStepLimit> emt_step_limits(const EmtAttachment& /*a*/) const { return {}; }
  // Stamps the device's elements, sets their initial currents and initialises its states from
  // the operating point.
  virtual void emt_attach(const EmtAttachment& a) = 0;
  // Before the step to t_next: sets its sources, adds its injections.
  virtual void emt_before_step(double t_next) = 0;
  // After the step (the circuit is at its new time): samples the solution, advances the
  // measurements the discrete logic looks at.
  virtual void emt_measure(double dt) = 0;
  // Then advances every other state over dt.
  virtual void emt_advance(double dt) = 0;
  virtual void emt_guards(double t, double* g) const = 0;
  virtual std::string emt_settle(double t) = 0;
  // The output channels; with metered_only, only the metered ones (the engine's meters need
  // them every step, the others only at the steps around an output instant).
  virtual void emt_outputs(double t, double* out, bool metered_only) const = 0;
  // "" when every state is finite and within physical bounds; else the offending quantity and
  // its value (the engine stops with a numerical failure).
  virtual std::string emt_check() const = 0;
  virtual std::string emt_describe() const = 0;
  // The current the device injects into its bus, per phase (system pu), at the circuit's
  // present time, for waveform records; false when it has none to report.
  virtual bool emt_bus_currents(double /*i_abc*/[3]) const { return false; }

  // ---- Discrete logic and outputs (both faces) ----------------------------------------------
  virtual const std::vector<GuardInfo>& guards() const = 0;
  // Guard k was found crossing zero at time t, rising (direction +1) or falling (−1): its
  // action (none for a kink); returns what happened, for the event log ("" for nothing).
  virtual std::string fire(int /*k*/, int /*direction*/, double /*t*/) { return ""; }
  // A fault cleared at t (protection, or the fault's end).
  virtual std::string on_fault_cleared(double /*t*/) { return ""; }
  virtual const std::vector<ChannelInfo>& channels() const = 0;

 private:
  std::string name_;
  std::size_t bus_;
};

}  // namespace ibrsim
