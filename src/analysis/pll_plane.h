// The post-fault ideal model in the PLL plane (Section IV-B, Fig. 12): eq. (13) with the
// traditional law (2) or the decoupled law (8)–(9), impedance loads, as the planar system
//   dδ/dt = K_p·U_cq(δ) + x_i,   dx_i/dt = K_i·U_cq(δ),   ω = K_p·U_cq(δ) + x_i,
// where U_cq(δ) is the algebraic PCC q-axis voltage at PLL angle δ. U_cq is tabulated once on
// the branch through the stable equilibrium (continuation both ways over one period) and
// extended periodically, so that one evaluation is an interpolation.
#pragma once

#include <vector>

#include "devices/gfl_converter/ideal_converter.h"

namespace ibrsim {

struct PlaneEquilibrium {
  double delta_rad = 0.0;
  bool stable = false;
  double lambda1 = 0.0, lambda2 = 0.0;  // eigenvalues (real parts when complex)
  bool complex_pair = false;
  // For a saddle: the stable eigenvector in (δ, x_i).
  double v_delta = 0.0, v_xi = 0.0;
};

class PllPlane {
 public:
  // `delta_s` and `u_s`: the stable equilibrium the table starts from (the pre-fault point).
  PllPlane(const IdealConverter& post, const PllParams& pll, double delta_s, double u_s,
           double step_deg = 0.1);

  double delta_s() const { return delta_s_; }
  const PllParams& pll() const { return pll_; }
  // False where the algebraic equations lost their solution while the table was built.
  bool valid(double delta) const;
  double u_cq(double delta) const;
  double du_cq(double delta) const;
  double omega(double delta, double xi) const { return pll_.kp * u_cq(delta) + xi; }
  double xi(double delta, double omega) const { return omega - pll_.kp * u_cq(delta); }
  void rhs(double delta, double xi, double& d_delta, double& d_xi) const {
    const double q = u_cq(delta);
    d_delta = pll_.kp * q + xi;
    d_xi = pll_.ki * q;
  }

  // A bound on the magnitude of the linearised system's eigenvalues anywhere on the table,
  // |K_p·U_cq'| + sqrt(K_i·|U_cq'|) (1/s): a fixed-step integrator needs steps below ~1/this.
  double rate_bound() const;

  // Equilibria (U_cq = 0) in one period [δ_s − π, δ_s + π), with their type.
  std::vector<PlaneEquilibrium> equilibria() const;

  // Forward classification of an initial state: the index k of the stable equilibrium
  // δ_s + 2πk the trajectory settles at (k = 0: the pre-fault one), or nullopt when it does not
  // settle within t_max_s or enters a region without solution. A trajectory more than 1.5 turns
  // away from δ_s is reported as k = ±99 (slipping). `timed_out`, when given, tells a
  // trajectory still moving at t_max_s from one that left the region with a solution.
  std::optional<int> settles_at(double delta, double xi, double t_max_s = 20.0, double dt_s = 1e-3,
                                bool* timed_out = nullptr) const;

 private:
  double wrap(double delta) const;  // into the table's period
  IdealConverter post_;
  PllParams pll_;
  double delta_s_, step_;
  int n_;  // table points over one period
  std::vector<double> q_;
  std::vector<char> ok_;
  std::vector<double> stable_deltas_;  // the stable equilibria in one period
};

}  // namespace ibrsim
