// The induction motor load, first-order (the paper's, SPEC.md §4): the steady-state equivalent
// circuit Z_s + jX_m ∥ (R_r/s + jX_r) on the motor's own base, with the slip as the one state:
//   2H·ds/dt = T_m − T_e,   T_e = P_airgap (ω_s = 1 pu),   T_m = T_0·(a + b·ω + c·ω²), ω = 1 − s.
#pragma once

#include <cstddef>
#include <string>

#include "core/complex.h"

namespace ibrsim {

struct MotorTorque {
  // T_m = T_0·(a + b·ω + c·ω²); default constant torque (the harsher case for voltage stability).
  double a = 1.0, b = 0.0, c = 0.0;
};

struct InductionMotorParams {
  std::string name;
  std::size_t bus = 0;
  double s_mva = 100.0;        // rating S_m: the motor's base
  double x_m_pu = 3.5;         // magnetising reactance
  double x_r_pu = 0.12;        // rotor leakage reactance
  double r_r_pu = 0.02;        // rotor resistance
  Complex z_s_pu{0.0, 0.295};  // stator impedance
  double h_s = 0.5;            // inertia constant on S_m
  MotorTorque torque;
  double p_mw = 100.0;  // electrical power drawn at the pre-fault operating point
};

// Input impedance on the motor base at slip s (s = 0: rotor branch open).
Complex motor_impedance_pu(const InductionMotorParams& m, double slip);

// Input admittance on the system base: (1/Z_m)·S_m/S_b.
Complex motor_admittance_system_pu(const InductionMotorParams& m, double slip, double s_base_mva);

// Electrical torque (= air-gap power at ω_s = 1) on the motor base at terminal voltage |V| (pu).
double motor_electrical_torque_pu(const InductionMotorParams& m, double slip, double v_pu);

// Mechanical load torque at slip s for a given T_0.
double motor_mechanical_torque_pu(const InductionMotorParams& m, double t0_pu, double slip);

// The slip of maximum electrical torque (the stable branch is 0 < s < this).
double motor_pull_out_slip(const InductionMotorParams& m);

}  // namespace ibrsim
