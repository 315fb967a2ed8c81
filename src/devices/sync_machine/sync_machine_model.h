// Synchronous machine and IEEE DC1A exciter equations (Sauer & Pai, Power System Dynamics and
// Stability, ch. 6–7; IEEE Std 421.5 DC1A), in machine per unit on the machine's MVA base, for
// the synchronous-machine device (sync_machine.h); docs/MODEL.md §13.
//
// Conventions (Sauer & Pai): generator currents (out of the machine); the network frame turns
// at ω0 and the rotor's q axis leads it by δ, so a network phasor X maps to the rotor's dq frame
// by x_d + j·x_q = X·e^{−j(δ − π/2)}. Stator transients are neglected and ω ≈ 1 in the stator
// (the phasor approximation); the electrical torque is the air-gap power.
//  - classical: E′ (magnitude) constant behind x′_d, states δ, ω;
//  - two-axis (fourth order): e′_q, e′_d behind x′_d, x′_q;
//  - subtransient (sixth order): adds ψ_1d, ψ_2q (damper windings) behind x″_d, x″_q.
// Saturation of the machine is not modelled (documented choice); the exciter's is.
#pragma once

#include <cstddef>
#include <string>

#include "core/complex.h"

namespace ibrsim {

enum class MachineModel { kClassical, kTwoAxis, kSubtransient };

struct SyncMachineParams {
  MachineModel model = MachineModel::kTwoAxis;
  double h_s = 3.0;    // inertia constant on the machine base
  double d_pu = 0.0;   // damping: torque (pu) per speed deviation (pu)
  double ra_pu = 0.0;  // stator resistance
  double xl_pu = 0.0;  // leakage reactance (subtransient model)
  double xd_pu = 1.0;  // synchronous reactances
  double xq_pu = 1.0;
  double xd1_pu = 0.2;  // transient x′_d, x′_q
  double xq1_pu = 0.2;
  double xd2_pu = 0.15;  // subtransient x″_d, x″_q
  double xq2_pu = 0.15;
  double td01_s = 6.0;  // open-circuit time constants T′_d0, T′_q0, T″_d0, T″_q0
  double tq01_s = 0.5;
  double td02_s = 0.03;
  double tq02_s = 0.05;
  // Sequence data (the RMS engine's sequence networks, docs/MODEL.md §16): x2 (0: the model's
  // x″_d, subtransient, or x′_d, the others), x0 and whether the neutral is solidly grounded
  // (default: not, the usual generator behind a delta-wound step-up transformer).
  double x2_pu = 0.0;
  double x0_pu = 0.0;
  bool grounded = false;
  // The negative-sequence reactance in force.
  double negative_sequence_x() const {
    if (x2_pu > 0.0) return x2_pu;
    return model == MachineModel::kSubtransient ? xd2_pu : xd1_pu;
  }
};

// Throws InputError (key `key_prefix` + the field) for parameters the model cannot use:
// reactances out of order (x_l < x″ < x′ ≤ x for the subtransient model, x′ ≤ x for two-axis),
// non-positive time constants or inertia, negative resistance or damping.
void check_machine_params(const SyncMachineParams& p, const std::string& key_prefix);

// The machine's states (machine pu; the fields a model does not have stay 0).
struct MachineState {
  double delta = 0.0;  // rotor angle, rad, against the network frame
  double omega = 1.0;  // speed, pu
  double eq1 = 0.0;    // e′_q (classical: |E′|)
  double ed1 = 0.0;    // e′_d (classical: 0)
  double psi1d = 0.0;  // ψ_1d (subtransient)
  double psi2q = 0.0;  // ψ_2q (subtransient)
};

// The rotor frame: x_d + j·x_q = X·e^{−j(δ − π/2)}, and back.
Complex to_rotor(Complex x, double delta);
Complex from_rotor(Complex dq, double delta);

// The voltage behind the stator's reactances in the rotor frame (e_d + j·e_q) and those
// reactances (x_d-axis, x_q-axis): (e′_d, e′_q) behind (x′_d, x′_q), or the subtransient
// (ψ″_q, ψ″_d) behind (x″_d, x″_q).
struct StatorSource {
  Complex e_dq;
  double x_d = 0.0, x_q = 0.0;
};
StatorSource stator_source(const SyncMachineParams& p, const MachineState& x);

// The stator's algebraic equations at terminal voltage v (network frame): the current out of
// the machine (network frame and rotor frame) and the electrical torque.
struct StatorSolution {
  Complex i;     // network frame
  Complex i_dq;  // i_d + j·i_q
  Complex v_dq;  // v_d + j·v_q
  double t_e = 0.0;
};
StatorSolution solve_stator(const SyncMachineParams& p, const MachineState& x, Complex v);

// The states' time derivatives for field voltage e_fd and mechanical torque t_m (pu), ω0 the
// network's angular frequency (rad/s).
MachineState machine_rates(const SyncMachineParams& p, double omega0, const MachineState& x,
                           const StatorSolution& st, double e_fd, double t_m);

// The steady state at terminal voltage v delivering s (network frame, machine pu): states with
// zero derivatives, the field voltage and the mechanical torque that hold it.
struct MachineInit {
  MachineState x;
  double e_fd = 0.0;
  double t_m = 0.0;
};
MachineInit initialize_machine(const SyncMachineParams& p, Complex v, Complex s);

// ---- IEEE DC1A exciter (IEEE Std 421.5-2016 §5.2, Sauer & Pai §4.2) ------------------------
// V_R: T_A·dV_R/dt = K_A·(V_ref − V_t − V_F) − V_R, held within [V_R,min, V_R,max] (a
// non-windup limit: at a limit the derivative that would pass it is zero);
// E_fd: T_E·dE_fd/dt = V_R − (K_E + S_E(E_fd))·E_fd;
// rate feedback V_F = (K_F/T_F)·E_fd − R_F with T_F·dR_F/dt = −R_F + (K_F/T_F)·E_fd;
// S_E(E) = A·e^{B·E} (A = 0: no saturation). The voltage transducer is ideal (T_R = 0).
struct Dc1aParams {
  double k_a = 20.0, t_a_s = 0.2;
  double k_e = 1.0, t_e_s = 0.314;
  double k_f = 0.063, t_f_s = 0.35;
  double v_rmax_pu = 5.0, v_rmin_pu = -5.0;
  double se_a = 0.0, se_b = 0.0;
};
void check_dc1a_params(const Dc1aParams& p, const std::string& key_prefix);

struct Dc1aState {
  double v_r = 0.0, e_fd = 0.0, r_f = 0.0;
};
double dc1a_saturation(const Dc1aParams& p, double e_fd);
Dc1aState dc1a_rates(const Dc1aParams& p, const Dc1aState& x, double v_t, double v_ref);

// The steady state holding field voltage e_fd at terminal voltage v_t, and its reference.
// Throws NumericalError when V_R would be beyond its limits.
struct Dc1aInit {
  Dc1aState x;
  double v_ref = 0.0;
};
Dc1aInit initialize_dc1a(const Dc1aParams& p, double e_fd, double v_t);

// ---- TGOV1 governor (IEEE PES-TR1 2013, PSS/E TGOV1) ----------------------------------------
// Valve: T_1·dx_1/dt = (P_ref − Δω/R) − x_1 within [V_min, V_max] (non-windup);
// turbine lead-lag: T_3·dx_2/dt = x_1 − x_2, P_m = x_2 + (T_2/T_3)·(x_1 − x_2) − D_t·Δω;
// the mechanical torque is P_m (ω ≈ 1, as the stator equations assume). Machine pu.
struct Tgov1Params {
  double r_pu = 0.05;  // droop
  double t1_s = 0.5;
  double v_max_pu = 1.0, v_min_pu = 0.0;
  double t2_s = 1.0, t3_s = 3.0;
  double dt_pu = 0.0;
};
void check_tgov1_params(const Tgov1Params& p, const std::string& key_prefix);

struct Tgov1State {
  double x1 = 0.0, x2 = 0.0;
};
Tgov1State tgov1_rates(const Tgov1Params& p, const Tgov1State& x, double omega, double p_ref);
double tgov1_torque(const Tgov1Params& p, const Tgov1State& x, double omega);
// The steady state delivering torque t_m at ω = 1 (P_ref = t_m). Throws NumericalError when the
// valve would be outside its limits.
Tgov1State initialize_tgov1(const Tgov1Params& p, double t_m);

// ---- The machine as a unit of a scenario -----------------------------------------------------
// How the unit is dispatched at the operating point: P and |V| (a PV generator), or |V| and
// angle (the reference machine of a network without a source).
struct MachineDispatch {
  double p_mw = 0.0;
  double v_pu = 1.0;
  bool slack = false;
  double angle_deg = 0.0;  // the slack's terminal angle
  // A starting point for the steady state (the power flow's solution); 0: none.
  Complex v_start{0.0, 0.0};
  Complex s_start_mva{0.0, 0.0};
};

struct MachineUnitParams {
  std::string name;
  std::size_t bus = 0;
  double s_mva = 100.0;  // the machine base
  SyncMachineParams machine;
  bool has_exciter = false;  // without: constant field voltage
  Dc1aParams exciter;
  bool has_governor = false;  // without: constant mechanical torque
  Tgov1Params governor;
  MachineDispatch dispatch;
};

}  // namespace ibrsim
