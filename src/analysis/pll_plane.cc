#include "analysis/pll_plane.h"

#include <algorithm>
#include <cmath>

namespace ibrsim {

PllPlane::PllPlane(const IdealConverter& post, const PllParams& pll, double delta_s, double u_s,
                   double step_deg)
    : post_(post), pll_(pll), delta_s_(delta_s) {
  n_ = static_cast<int>(std::lround(360.0 / step_deg));
  step_ = 2.0 * kPi / n_;
  q_.assign(n_ + 1, 0.0);
  ok_.assign(n_ + 1, 0);
  // Node j is at δ_s − π + j·step. Continuation from δ_s (node n/2) both ways.
  const int mid = n_ / 2;
  auto fill = [&](int from, int to, int dir) {
    double u = u_s;
    for (int j = from; j != to + dir; j += dir) {
      const double d = delta_s_ - kPi + j * step_;
      const auto e = track_equilibrium(post_, d, u);
      if (!e) break;  // the branch ends: no solution beyond (loss of synchronism there)
      u = e->u_pu;
      q_[j] = e->u_pu * std::sin(e->theta_v_rad);
      ok_[j] = 1;
    }
  };
  fill(mid, n_, +1);
  fill(mid, 0, -1);
  for (const auto& e : equilibria())
    if (e.stable) stable_deltas_.push_back(e.delta_rad);
}

double PllPlane::wrap(double delta) const {
  // Position in [0, 2π) relative to δ_s − π.
  double x = std::fmod(delta - (delta_s_ - kPi), 2.0 * kPi);
  if (x < 0.0) x += 2.0 * kPi;
  return x;
}

bool PllPlane::valid(double delta) const {
  const double x = wrap(delta) / step_;
  const int j = std::min(static_cast<int>(x), n_ - 1);
  return ok_[j] && ok_[j + 1];
}

double PllPlane::u_cq(double delta) const {
  const double x = wrap(delta) / step_;
  const int j = std::min(static_cast<int>(x), n_ - 1);
  const double a = x - j;
  return q_[j] + a * (q_[j + 1] - q_[j]);
}

double PllPlane::du_cq(double delta) const {
  const double h = step_;
  return (u_cq(delta + h) - u_cq(delta - h)) / (2.0 * h);
}

std::vector<PlaneEquilibrium> PllPlane::equilibria() const {
  std::vector<PlaneEquilibrium> out;
  for (int j = 0; j < n_; ++j) {
    if (!ok_[j] || !ok_[j + 1]) continue;
    const double a = q_[j], b = q_[j + 1];
    if (!(a == 0.0 || a * b < 0.0)) continue;
    PlaneEquilibrium e;
    e.delta_rad = delta_s_ - kPi + (j + (a == 0.0 ? 0.0 : a / (a - b))) * step_;
    // Linearisation: J = [[K_p·f', 1], [K_i·f', 0]], f = U_cq(δ).
    const double fp = du_cq(e.delta_rad);
    const double tr = pll_.kp * fp, det = -pll_.ki * fp;
    const double disc = tr * tr - 4.0 * det;
    if (disc >= 0.0) {
      e.lambda1 = 0.5 * (tr + std::sqrt(disc));
      e.lambda2 = 0.5 * (tr - std::sqrt(disc));
    } else {
      e.lambda1 = e.lambda2 = 0.5 * tr;
      e.complex_pair = true;
    }
    e.stable = det > 0.0 && tr < 0.0;
    if (det < 0.0) {  // saddle: stable eigenvector for λ2 < 0, (J − λI)v = 0 -> v = (1, λ − K_p f')
      const double vx = 1.0, vy = e.lambda2 - tr;
      const double n = std::hypot(vx, vy);
      e.v_delta = vx / n;
      e.v_xi = vy / n;
    }
    out.push_back(e);
  }
  return out;
}

double PllPlane::rate_bound() const {
  double r = 0.0;
  for (int j = 0; j < n_; ++j) {
    if (!ok_[j] || !ok_[j + 1]) continue;
    const double fp = std::fabs((q_[j + 1] - q_[j]) / step_);
    r = std::max(r, pll_.kp * fp + std::sqrt(pll_.ki * fp));
  }
  return r;
}

std::optional<int> PllPlane::settles_at(double delta, double xi, double t_max_s, double dt,
                                        bool* timed_out) const {
  const double tol_d = deg_to_rad(1.0), tol_w = 1.0;
  const long steps = static_cast<long>(t_max_s / dt);
  if (timed_out) *timed_out = false;
  for (long n = 0; n <= steps; ++n) {
    if (!valid(delta)) return std::nullopt;
    // More than one and a half turns away: a pole slip, possibly a running solution (the
    // integrator winding up); no need to follow it further.
    if (std::fabs(delta - delta_s_) > 3.0 * kPi) return delta > delta_s_ ? 99 : -99;
    const double w = omega(delta, xi);
    if (std::fabs(w) < tol_w) {
      for (double ds : stable_deltas_) {
        const double k = std::round((delta - ds) / (2.0 * kPi));
        if (std::fabs(delta - ds - 2.0 * kPi * k) < tol_d) {
          // Index relative to the pre-fault equilibrium δ_s.
          const double shift = std::round((ds - delta_s_) / (2.0 * kPi));
          return static_cast<int>(k + shift);
        }
      }
    }
    double k1d, k1x, k2d, k2x, k3d, k3x, k4d, k4x;
    rhs(delta, xi, k1d, k1x);
    rhs(delta + 0.5 * dt * k1d, xi + 0.5 * dt * k1x, k2d, k2x);
    rhs(delta + 0.5 * dt * k2d, xi + 0.5 * dt * k2x, k3d, k3x);
    rhs(delta + dt * k3d, xi + dt * k3x, k4d, k4x);
    delta += dt / 6.0 * (k1d + 2 * k2d + 2 * k3d + k4d);
    xi += dt / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x);
  }
  if (timed_out) *timed_out = true;
  return std::nullopt;
}

}  // namespace ibrsim
