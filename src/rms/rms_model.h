// The phasor-domain (RMS) model of a scenario as a semi-explicit DAE  F(t, y, y') = 0:
// port voltages (algebraic), per converter the PLL (eq. 1), measurement filters, transport
// delay stages, current response and DC link, per motor the slip. A lag with a zero time
// constant becomes an algebraic equation, so `dynamics` all zero is the ideal converter of
// eq. (13). The discrete state (LVRT logic per converter, applied faults) changes only at
// events, located by root functions and time events.
#pragma once

#include <string>
#include <vector>

#include "control/lvrt.h"
#include "io/scenario.h"
#include "rms/ports.h"
#include "rms/steady_state.h"

namespace ibrsim {

// Variables of one converter, offsets within its block.
enum ConverterVar : int {
  kDelta = 0,
  kPllIntegrator,
  kUdMeas,
  kUqMeas,
  kDelay1D,
  kDelay1Q,
  kDelay2D,
  kDelay2Q,
  kId,
  kIq,
  kUdc,  // the DC-link variables exist only when the converter has a DC-link model
  kDcIntegrator,
  kConverterVars
};
constexpr int kConverterVarsNoDc = kUdc;

// Root functions of one converter.
enum ConverterRoot : int {
  kRootLvrtLevel = 0,  // U_meas crosses U_low (entry) or the exit level
  kRootDecoupledDue,   // t crosses entry + t_act
  kRootRelease,        // |θ_meas| crosses the release threshold
  kRootSaturation,     // K_q·(U_low − U) crosses I_max (limiter kink)
  kRootDLimit,         // √(I_max² − I_cq²) crosses I_cd,ref (limiter kink)
  kRootExitHold,       // t crosses the end of the exit-hold time
  kRootChopper,        // u_dc crosses the chopper level
  kRootDcClamp,        // the DC-voltage PI reaches or leaves its clamp
  kConverterRoots
};

// Instantaneous quantities of one converter at a point (y).
struct ConverterView {
  Complex v;           // PCC voltage
  Complex u_pll;       // PCC voltage in the PLL frame (U_cd + j·U_cq)
  double delta = 0.0;  // PLL angle
  double omega = 0.0;  // PLL frequency deviation, rad/s
  double u_meas = 0.0, theta_meas = 0.0;
  DqCurrent i;                    // actual current, PLL frame, converter base
  Complex i_sys;                  // injected current, system base
  double p_pu = 0.0, q_pu = 0.0;  // system base
  double u_dc = 1.0;
  double i_d_ref = 0.0;
};

// What the roots found at one instant did.
struct RootOutcome {
  std::string what;       // a description of the events ("" when nothing to report)
  bool discrete = false;  // an LVRT-logic root: equations or root functions may have changed
};

class RmsModel {
 public:
  RmsModel(const Scenario& s, PortNetwork& ports, const SteadyState& ss);

  int size() const { return n_; }
  int num_roots() const { return static_cast<int>(converters_.size()) * kConverterRoots; }
  const std::vector<double>& initial_y() const { return y0_; }
  // 1 for differential variables, 0 for algebraic ones (IDA's id vector).
  const std::vector<double>& differential() const { return diff_; }

  void residual(double t, const double* y, const double* yp, double* r) const;
  // The structural sparsity of ∂F/∂y + c·∂F/∂y': for each variable (column), the residuals
  // (rows) it can enter in any mode, its own row included. A superset of the numerical pattern
  // at every state (a test checks it), so that a Jacobian by grouped differences is exact.
  std::vector<std::vector<int>> jacobian_pattern() const;
  void roots(double t, const double* y, double* g) const;

  // Discrete state.
  std::vector<LvrtLogic>& logic() { return logic_; }
  const std::vector<LvrtLogic>& logic() const { return logic_; }
  // The applied faults, and the faults whose trip_branches have opened (they stay open).
  void set_faults(const std::vector<bool>& active, const std::vector<bool>& tripped = {});
  const std::vector<bool>& faults() const { return active_faults_; }
  const std::vector<bool>& tripped() const { return tripped_; }

  // Applies the transitions for the roots found at t (IDA's rootsfound, ±1 per function).
  // Limiter kinks are reported but change no discrete state.
  RootOutcome on_roots(double t, const double* y, const int* found);
  // After a discontinuity (fault applied or cleared) the voltages jump, so no root function can
  // see the thresholds they jumped over: polls the LVRT logic (update_lvrt_logic, the same code
  // a fixed-step engine uses) at t, re-solving the algebraic equations after every mode change,
  // until the mode is consistent with the voltages. Returns a description of what changed.
  std::string settle(double t, std::vector<double>& y, std::vector<double>& yp);

  // Solves the algebraic variables for fixed differential ones and returns consistent y'.
  // Throws NumericalError when the algebraic equations have no solution.
  void make_consistent(double t, std::vector<double>& y, std::vector<double>& yp) const;

  ConverterView converter(std::size_t c, const double* y) const;
  double motor_slip(std::size_t m, const double* y) const { return y[motor_offset(m)]; }
  int converter_offset(std::size_t c) const { return conv_off_[c]; }
  // The motor's slip; a third-order motor's E' (re, im) follow it.
  int motor_offset(std::size_t m) const { return motor_off_[m]; }
  const PortNetwork& ports() const { return *ports_; }

  // A readable account of the state for error messages.
  std::string describe(const double* y) const;

 private:
  const Scenario* s_;
  PortNetwork* ports_;
  int n_ = 0;
  std::vector<int> conv_off_, motor_off_;  // first variable of each converter, motor
  std::vector<double> y0_, diff_;
  std::vector<double> p_in_, i_d0_, motor_t0_;
  std::vector<const GflConverterParams*> converters_;
  std::vector<LvrtLogic> logic_;
  std::vector<bool> active_faults_, tripped_;
  const PortEquivalent* eq_ = nullptr;
  mutable std::vector<Complex> injection_;  // residual() scratch: port current injections
  std::optional<double> clearing_s_;        // of the first fault: activation = "at_clearing"
};

}  // namespace ibrsim
