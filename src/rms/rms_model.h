// The phasor-domain (RMS) model of a scenario as a semi-explicit DAE  F(t, y, y') = 0: the node
// voltages (algebraic, two per node) with the network's rows in one of two formulations
// (rms/network_rows.h: the ports' dense equivalent, or every bus and its current balance), and
// each device's variables with its residual rows (Device::rms_residual). The model holds no
// device equation: it loops over the devices. The discrete state (each device's mode, the
// applied faults) changes only at events, located by the devices' guards and by time events.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "io/scenario.h"
#include "rms/negative_sequence_rows.h"
#include "rms/network_rows.h"
#include "sim/device_set.h"

namespace ibrsim {

// What the guards found at one instant did.
struct RootOutcome {
  std::string what;       // a description of the events ("" when nothing to report)
  bool discrete = false;  // a non-kink guard fired: equations or guards may have changed
};

// The words that follow "the algebraic equations have no solution" for these devices: a hint
// that names only what the scenario has (an ideal converter with the decoupled law, an ideal
// converter), else "".
std::string no_solution_hint(const DeviceSet& devices);

class RmsModel {
 public:
  // v_node: the steady state's node voltages (SteadyState::v_node), in the formulation of net.
  // neg: the negative-sequence rows when devices inject negative-sequence current (their
  // unknowns follow the node voltages: variables 2·nodes() … 2·nodes() + 2·neg->size() − 1).
  RmsModel(const Scenario& s, DeviceSet& devices, NetworkRows& net,
           const std::vector<Complex>& v_node, NegativeSequenceRows* neg = nullptr);

  int size() const { return n_; }
  int num_roots() const { return static_cast<int>(guard_of_root_.size()); }
  const std::vector<double>& initial_y() const { return y0_; }
  // 1 for differential variables, 0 for algebraic ones (IDA's id vector).
  const std::vector<double>& differential() const { return diff_; }
  // +1, −1 or 0 per root function: the crossing direction that counts (IDASetRootDirection).
  const std::vector<int>& root_directions() const { return root_dir_; }

  // Returns false when the residual is not finite (the integrator then cuts its step).
  bool residual(double t, const double* y, const double* yp, double* r) const;
  // The structural sparsity of ∂F/∂y + c·∂F/∂y': for each variable (column), the residuals
  // (rows) it can enter in any mode, its own row included. A superset of the numerical pattern
  // at every state (a test checks it), so that a Jacobian by grouped differences is exact.
  std::vector<std::vector<int>> jacobian_pattern() const;
  void roots(double t, const double* y, double* g) const;

  // The applied faults, and the faults whose trip_branches have opened (they stay open).
  void set_faults(const std::vector<bool>& active, const std::vector<bool>& tripped = {});
  const std::vector<bool>& faults() const { return active_faults_; }
  const std::vector<bool>& tripped() const { return tripped_; }

  // The actions of the guards found crossing at t (IDA's rootsfound, ±1 per function).
  RootOutcome on_roots(double t, const double* y, const int* found);
  // Tells every device that a fault has cleared; returns what changed.
  std::string on_fault_cleared(double t);
  // Makes every device's mode consistent with the state (Device::rms_settle), re-solving the
  // algebraic equations after every change, until nothing changes: after a time event, where
  // the voltages jump over thresholds no guard can see, and after guards fired. Returns a
  // description of what changed.
  std::string settle(double t, std::vector<double>& y, std::vector<double>& yp);

  // Solves the algebraic variables for fixed differential ones and returns consistent y'.
  // Throws NumericalError when the algebraic equations have no solution.
  void make_consistent(double t, std::vector<double>& y, std::vector<double>& yp) const;
  // The Newton step of make_consistent: dx over the algebraic variables `alg` at (t, y) with
  // their residuals fa (y' = 0); an empty vector when the matrix is singular. By default dense
  // differences and a full-pivoting LU; a sparse formulation sets its own.
  using NewtonStep =
      std::function<Eigen::VectorXd(double t, const std::vector<double>& y,
                                    const std::vector<int>& alg, const Eigen::VectorXd& fa)>;
  void set_newton_step(NewtonStep step) { newton_step_ = std::move(step); }

  // The current each device injects at its bus (system pu) at the state y: what the network
  // equations see (it depends on y alone, not on y').
  std::vector<Complex> device_injections(double t, const double* y) const;
  // The negative-sequence rows (nullptr without negative-sequence sources), the sources'
  // negative-sequence currents at y (system pu, in the rows' order) and their buses'
  // negative-sequence voltages (the rows' unknowns).
  const NegativeSequenceRows* negative_sequence() const { return neg_; }
  // The first of the negative-sequence rows' unknowns (two per source; their rows likewise).
  int negative_offset() const { return neg_off_; }
  std::vector<Complex> negative_sequence_currents(double t, const double* y) const;
  Complex source_negative_voltage(std::size_t m, const double* y) const;
  // The positive-sequence currents the sources (their currents i2, negative_sequence_currents)
  // inject through the unbalanced fault (at its bus) or the open conductor (at its branch's two
  // ends), by bus; empty without sources or without either applied.
  std::vector<std::pair<std::size_t, Complex>> fault_injection(
      const std::vector<Complex>& i2) const;

  const DeviceSet& devices() const { return *devices_; }
  int device_offset(std::size_t i) const { return dev_off_[i]; }
  Complex device_voltage(std::size_t i, const double* y) const;
  const NetworkRows& network() const { return *net_; }

  // A readable account of the state for error messages: the first kDescribedDevices devices
  // (an error names its offending quantity first; a system of thousands of machines would make a
  // message of hundreds of kB).
  static constexpr std::size_t kDescribedDevices = 12;
  std::string describe(const double* y) const;
  // "" when every device's state is within its bounds (Device::rms_check), else the first
  // offending quantity.
  std::string check_states(const double* y) const;

 private:
  DeviceSet* devices_;
  NetworkRows* net_;
  NegativeSequenceRows* neg_ = nullptr;
  int neg_off_ = 0;  // the first negative-sequence unknown
  int n_ = 0;
  std::vector<int> dev_off_;  // first variable of each device
  std::vector<double> y0_, diff_;
  std::vector<std::pair<std::size_t, int>> guard_of_root_;  // (device, guard) per root
  std::vector<int> root_off_;                               // first root of each device
  std::vector<int> root_dir_;
  std::vector<bool> active_faults_, tripped_;
  NewtonStep newton_step_;
  mutable std::vector<Complex> injection_;  // residual() scratch: node current injections
  mutable std::vector<Complex> i2_;         // residual() scratch: the sources' I2
};

}  // namespace ibrsim
