// The synchronous machine as a device (devices/device.h), with its optional IEEE DC1A exciter
// and TGOV1 governor, on the equations of sync_machine_model.h (docs/MODEL.md §13):
//  - Steady state: the current it delivers, from its dispatch: P and |V| (a PV unit), or |V| and
//    the angle (the reference of a network without a source). The rotor angle, fluxes, field
//    voltage and the controllers' states follow from that operating point.
//  - Phasor face: δ, ω and the model's fluxes (classical: none; two-axis: e′_q, e′_d;
//    subtransient: also ψ_1d, ψ_2q), then V_R, E_fd, R_F of the exciter and x_1, x_2 of the
//    governor; the stator algebraic, so the injected current is a function of the states and
//    the bus voltage.
//  - EMT face: a voltage behind the reactance the model's source stands behind (x′_d, or x″_d for
//    the subtransient model) and r_a, per phase a controlled source in the three-phase circuit,
//    so the stator current is a circuit state (its DC offset after a fault included); the
//    saliency x_q ≠ x_d enters the source voltage through the last step's i_q. The rotor, the
//    exciter and the governor are integrated at the EMT step (RK2) from the sampled current.
//  - Guards: the exciter's and the governor's limits, as kinks.
#pragma once

#include <vector>

#include "core/per_unit.h"
#include "devices/device.h"
#include "devices/sync_machine/sync_machine_model.h"

namespace ibrsim {

class SyncMachine final : public Device {
 public:
  enum Channel : int { kChDelta = 0, kChSpeed, kChP, kChQ, kChU, kChEfd, kChTe, kChTm };

  SyncMachine(const MachineUnitParams& p, const SystemBase& base);

  const char* kind() const override { return "machine"; }
  const MachineUnitParams& params() const { return p_; }
  // The rotor angle at the operating point (rad, network frame).
  double delta0_rad() const { return init_.x.delta; }
  // The machine as a source behind its transient impedance at the operating point (system pu):
  // E′ = V + Z′·I with Z′ = (r_a + j·x′_d)·S_b/S_m, the Section III view of it (saliency
  // x′_q ≠ x′_d neglected).
  Thevenin transient_source() const {
    const Complex z = Complex(p_.machine.ra_pu, p_.machine.xd1_pu) / k_;
    return {v0_ + z * i0_, z};
  }

  int steady_size() const override { return 2; }
  bool steady_guess(const Thevenin& alone, double* x, Complex* v_guess) const override;
  Complex steady_equations(Complex v, const double* x, double* r) const override;
  void set_operating_point(Complex v, const double* x) override;
  Complex operating_injection() const override { return i0_; }

  const std::vector<VariableInfo>& rms_variables() const override { return vars_; }
  void rms_initial(double* y) const override;
  Complex rms_residual(double t, Complex v, const double* y, const double* yp,
                       double* r) const override;
  RmsPattern rms_pattern() const override;
  void rms_guards(double t, Complex v, const double* y, double* g) const override;
  std::string rms_settle(double, Complex, const double*) override { return ""; }
  void rms_outputs(double t, Complex v, const double* y, double* out) const override;
  std::string rms_describe(Complex v, const double* y) const override;
  std::string rms_check(Complex v, const double* y) const override;
  // Negative sequence: r_a + j·x2 with x2 = x2_pu, by default x″_d (subtransient model) or x′_d
  // (the others), on the system base. Zero sequence: r_a + j·x0 with a solidly grounded neutral
  // (grounded = true), else open (the default: an ungrounded neutral).
  Complex rms_negative_sequence_admittance() const override {
    return k_ / Complex(p_.machine.ra_pu, p_.machine.negative_sequence_x());
  }
  Complex rms_zero_sequence_admittance() const override {
    if (!p_.machine.grounded) return 0.0;
    return k_ / Complex(p_.machine.ra_pu, p_.machine.x0_pu);
  }

  // The EMT face is three voltage sources from ground behind r_a + j·x_src (x″_d or x′_d): its
  // negative and zero sequences are that impedance, the neutral grounded. An x2_pu other than
  // x_src, or grounded = true with an x0_pu other than x_src, is refused (InputError, the key).
  void emt_validate(const EmtAttachment& a) const override;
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
  const std::vector<ChannelInfo>& channels() const override { return channels_; }

 private:
  // Every state of the unit (machine pu).
  struct State {
    MachineState m;
    Dc1aState e;
    Tgov1State g;
  };
  State unpack(const double* y) const;
  void pack(const State& s, double* y) const;
  // Time derivatives at terminal voltage v with the stator solution st.
  State rates(const State& s, const StatorSolution& st, double v_t) const;
  double field_voltage(const State& s) const { return p_.has_exciter ? s.e.e_fd : init_.e_fd; }
  double mech_torque(const State& s) const {
    return p_.has_governor ? tgov1_torque(p_.governor, s.g, s.m.omega) : init_.t_m;
  }
  void guard_values(const State& s, double* g) const;
  void outputs(const State& s, const StatorSolution& st, Complex v, double* out) const;
  std::string describe(const State& s, Complex v) const;
  // "" when every state is finite and within the bounds no machine survives, else the quantity.
  std::string check(const State& s) const;

  MachineUnitParams p_;
  SystemBase base_;
  double k_;  // S_m / S_b
  std::vector<VariableInfo> vars_;
  std::vector<ChannelInfo> channels_;
  std::vector<GuardInfo> guards_;
  // Indices of the phasor-face variables (−1: absent).
  int i_eq1_ = -1, i_ed1_ = -1, i_psi1d_ = -1, i_psi2q_ = -1, i_vr_ = -1, i_efd_ = -1, i_rf_ = -1,
      i_x1_ = -1, i_x2_ = -1;

  // The operating point.
  Complex v0_, i0_;  // terminal voltage, injected current (system pu)
  MachineInit init_;
  double v_ref_ = 0.0;  // exciter reference
  State s0_;

  // EMT face.
  struct Emt {
    class EmtCircuit* circuit = nullptr;
    int node[3] = {-1, -1, -1};
    int el[3] = {-1, -1, -1};  // the controlled sources (balanced scenarios)
    // Under unbalance the stator is a coupled source (its zero-sequence path explicit): the
    // group's index, -1 otherwise.
    int coupled = -1;
    double phase_current(int ph) const;
    double w0 = 0.0, h = 0.0;
    double x_src = 0.0;  // the d-axis reactance the source stands behind (machine pu)
    State x;
    Complex v, i;  // sampled terminal voltage and current (network frame, machine pu)
    // to_rotor's and from_rotor's rotations of the last three angles δ asked for (a step asks
    // for the same three several times: ten sincos a step without them, four with them).
    struct Turn {
      double delta = 0.0;
      Complex to, from;  // e^{−j(δ − π/2)}, e^{j(δ − π/2)} (from: once asked for)
      bool has_from = false;
    };
    mutable Turn turn[3];
    mutable int turns = 0, turn_next = 0;
  } emt_;
  // to_rotor and from_rotor (sync_machine_model.h) with the rotations remembered: the same bits.
  const Emt::Turn& emt_turn(double delta) const;
  Complex emt_to_rotor(Complex x, double delta) const { return x * emt_turn(delta).to; }
  Complex emt_from_rotor(Complex dq, double delta) const;
  // The source voltage (network frame, machine pu) for the states x and the current i.
  Complex emt_source(const State& x, Complex i) const;
  StatorSolution emt_stator(const State& x, Complex v, Complex i) const;
};

}  // namespace ibrsim
