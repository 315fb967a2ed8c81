// `ibrsim smallsignal`: the RMS engine's DAE linearised at an operating point, its algebraic
// variables eliminated, and the eigenvalues, damping ratios, frequencies, participation factors
// and mode shapes of the state matrix (issue #27, docs/MODEL.md §17; the numerics are
// analysis/smallsignal.h). The operating points:
//  - pre_fault: the RMS engine's settled initial state (the steady state of the scenario);
//  - on_fault / post_fault: the RMS steady state with the fault applied / after it cleared (its
//    branches tripped): Newton on F(y, 0) = 0 from the pre-fault point with the devices' modes
//    made consistent (the LVRT logic's timers run out: the modes a lasting fault ends in);
//    where Newton finds none the result says so (`equilibrium` false, and why), with no modes;
//  - t=SECONDS: the state of a simulation at that instant, frozen (a linearisation along the
//    trajectory, not an equilibrium; the result says so and how far the state is from rest).
// The LVRT modes, the limits and the other discrete states in force at the point are reported
// per device (its mode channels, its description, its limiters' guard values).
#pragma once

#include <complex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "analysis/smallsignal.h"
#include "core/text.h"
#include "io/scenario.h"

namespace ibrsim {

struct SmallSignalOptions {
  std::string at = "pre_fault";  // pre_fault | on_fault | post_fault | t=SECONDS
  std::string fault;             // the fault of on_fault / post_fault (default: the first)
  int modes = 5;                 // least-damped modes listed with their states and shapes
  // A shift σ ("RE", "RE+IMj", "IMj"): the `modes` eigenvalues nearest it by shift-and-invert
  // (Spectra) instead of every eigenvalue. Empty: every eigenvalue up to dense_max_states
  // states, above that the least-damped modes found near kLeastDampedShifts.
  std::string sigma;
  int dense_max_states = 2000;
  OptionNaming naming = OptionNaming::kCli;
};

// The shifts of a large system's search for its least-damped modes: j·2π·f, f in Hz.
inline const std::vector<double> kLeastDampedShiftsHz = {0.1, 0.3, 0.6,  1.0,  1.5,  2.0, 3.0,
                                                         5.0, 8.0, 12.0, 20.0, 35.0, 60.0};

struct SmallSignalState {
  std::string name;  // "<device>.<variable>"
  std::string device, variable, unit;
  double value = 0.0;       // at the operating point
  double derivative = 0.0;  // its y' there (0 at an equilibrium)
};

// What a device has in force at the point.
struct SmallSignalDevice {
  std::string name, kind, description;
  std::vector<std::pair<std::string, bool>> modes;  // its mode channels (lvrt_active, ...)
  // Its limiters (kink guards) armed at the point, with the guard's value: the sign says the
  // side of the limit, |value| < 1e-6 a corner (the linearisation is then one-sided).
  std::vector<std::pair<std::string, double>> limits;
};

struct SmallSignalResult {
  std::string scenario, at, fault;
  double t_s = 0.0;  // the instant of the point (t=; the fault's start or clearing otherwise)
  bool equilibrium = false;
  std::string equilibrium_note;       // why not, or what kind of point it is
  double max_state_derivative = 0.0;  // max |x'| at the point (0 at an equilibrium)
  int variables = 0, algebraic = 0;
  std::vector<SmallSignalState> states;
  std::vector<SmallSignalDevice> devices;
  EigenAnalysis eigen;     // empty when there is no equilibrium
  std::vector<int> least;  // indices into eigen.modes of the least-damped modes
  double gy_rcond = 1.0;   // of the eliminated algebraic block
  // How the eigenvalues were found: "dense" (every eigenvalue of A) or "shift_invert" (those
  // nearest `shifts`); the Jacobian "dense" (differences of every column) or "sparse" (grouped
  // differences over the pattern, `jacobian_groups` groups: the buses' formulation, a shift).
  std::string eigen_method = "dense", jacobian = "dense";
  std::vector<std::complex<double>> shifts;
  int jacobian_groups = 0;
  ShiftInvertStats shift_invert;
  std::vector<std::string> notes;
  // t=: the RMS engine's run to the same instant against the frozen state's channels.
  double engine_check_difference = -1.0;  // < 0: not compared
  std::string engine_check_channel;
};

// Throws InputError for a bad --at, an unknown --fault, on_fault/post_fault without a fault, a
// t outside the run, a scenario with no device or no dynamic state; NumericalError for a
// singular g_y or a failed frozen-state integration. No equilibrium is a result.
SmallSignalResult small_signal(const Scenario& s, const SmallSignalOptions& o);

nlohmann::json smallsignal_json(const SmallSignalResult& r);
// The stdout table: every eigenvalue (re, im, f, ζ), then the least-damped modes' dominant
// states.
std::string smallsignal_table(const SmallSignalResult& r);

}  // namespace ibrsim
