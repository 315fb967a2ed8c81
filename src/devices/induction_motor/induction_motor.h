// The induction motor as a device (devices/device.h), with the equations of
// induction_motor_model.h:
//  - Phasor face: first order (the paper's; the slip, the equivalent circuit as an admittance) or
//    third order (the slip and E' behind the transient impedance), `model` of the scenario.
//  - EMT face: always the fifth-order flux model (stator and rotor flux, slip) in the stationary
//    frame, integrated by RK4 at the EMT step and injected as a current, with a compensated
//    terminal resistor against the trapezoidal ringing.
//  - Steady state: the slip at which the motor draws its p_mw; T_0 of the torque law from it.
//  - Guard: the rotor stalling (s = 1, where the load holds the rotor), a kink.
#pragma once

#include <vector>

#include "core/per_unit.h"
#include "devices/device.h"
#include "devices/induction_motor/induction_motor_model.h"

namespace ibrsim {

class InductionMotor final : public Device {
 public:
  enum Var : int { kSlip = 0, kEmfRe, kEmfIm };  // E' only for the third-order model
  enum Channel : int { kChSlip = 0, kChSpeed, kChTorque, kChP, kChQ };

  InductionMotor(const InductionMotorParams& p, const SystemBase& base);

  const char* kind() const override { return "motor"; }
  const InductionMotorParams& params() const { return p_; }
  double slip0() const { return slip0_; }

  int steady_size() const override { return 1; }
  bool steady_guess(const Thevenin& alone, double* x, Complex* v_guess) const override;
  Complex steady_equations(Complex v, const double* x, double* r) const override;
  void steady_limit(double* x) const override;
  void set_operating_point(Complex v, const double* x) override;
  Complex operating_injection() const override;

  const std::vector<VariableInfo>& rms_variables() const override { return vars_; }
  void rms_initial(double* y) const override;
  Complex rms_residual(double t, Complex v, const double* y, const double* yp,
                       double* r) const override;
  RmsPattern rms_pattern() const override;
  void rms_guards(double t, Complex v, const double* y, double* g) const override;
  std::string rms_settle(double, Complex, const double*) override { return ""; }
  void rms_outputs(double t, Complex v, const double* y, double* out) const override;
  std::string rms_describe(Complex v, const double* y) const override;
  // Negative sequence: the equivalent circuit at slip 2 − s0 (the operating point's slip; the
  // field turns against the rotor). Zero sequence: open (an ungrounded or delta stator).
  Complex rms_negative_sequence_admittance() const override;

  std::vector<EmtStepLimit> emt_step_limits(const EmtAttachment& a) const override;
  void emt_attach(const EmtAttachment& a) override;
  void emt_before_step(double t_next) override;
  void emt_measure(double dt) override;
  void emt_advance(double dt) override;
  void emt_guards(double t, double* g) const override;
  std::string emt_settle(double) override { return ""; }
  void emt_outputs(double t, double* out, bool metered_only) const override;
  std::string emt_check() const override;
  std::string emt_describe() const override;
  bool emt_bus_currents(double i_abc[3]) const override;

  const std::vector<GuardInfo>& guards() const override { return guards_; }
  std::string fire(int k, int direction, double t) override;
  const std::vector<ChannelInfo>& channels() const override { return channels_; }

 private:
  // Drawn current (motor base) and electrical torque at the phasor state.
  struct Phasor {
    Complex i;  // drawn from the bus, motor base
    double t_e = 0.0;
  };
  Phasor rms_phasor(Complex v, const double* y) const;
  // dω/dt's numerator: T_m − T_e, with a stalled rotor (s >= 1) held by the load.
  double net_torque(double slip, double t_e) const;
  void outputs(double slip, double t_e, Complex s_drawn, double* out) const;

  InductionMotorParams p_;
  SystemBase base_;
  double k_;  // S_m / S_b
  std::vector<VariableInfo> vars_;
  std::vector<ChannelInfo> channels_;
  std::vector<GuardInfo> guards_;

  Complex v0_;
  double slip0_ = 0.0, t0_ = 0.0;

  // EMT face: the fifth-order model.
  struct Flux {
    Complex psi_s, psi_r;  // flux linkages (pu·s, motor base), stationary frame
    double slip = 0.0;
  };
  struct Emt {
    EmtCircuit* circuit = nullptr;
    int node[3] = {-1, -1, -1};
    double w0 = 0.0, h = 0.0;
    Complex w0h;  // e^{jω0·h}
    double lss = 0.0, lrr = 0.0, lm = 0.0, det = 0.0;
    Flux x;
    Complex vs;  // stationary-frame voltage space vector at the last sample
  } emt_;
  void currents(const Flux& x, Complex& is, Complex& ir) const;
};

}  // namespace ibrsim
