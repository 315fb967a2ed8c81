#include "rms/steady_state.h"

#include <cmath>

#include <fmt/format.h>
#include <Eigen/Dense>

#include "analysis/ideal_converter.h"
#include "core/error.h"

namespace ibrsim {

DqCurrent steady_current(const GflConverterParams& c, double u_pu) {
  return gfl_current_command(
      c, u_pu, 0.0, {c.lvrt.strategy != LvrtStrategy::kNone && u_pu < c.lvrt.u_low_pu, false},
      c.refs.i_d_ref_pu);
}

namespace {

struct Layout {
  std::size_t np, nc, nm;
  std::size_t n() const { return 2 * np + nc + nm; }
};

Eigen::VectorXd residual(const Scenario& s, PortNetwork& ports, const PortEquivalent& eq,
                         const Layout& L, const Eigen::VectorXd& x) {
  Eigen::VectorXd r(static_cast<Eigen::Index>(L.n()));
  std::vector<Complex> v(L.np), inj(L.np, 0.0);
  for (std::size_t p = 0; p < L.np; ++p) v[p] = {x(2 * p), x(2 * p + 1)};
  for (std::size_t c = 0; c < L.nc; ++c) {
    const auto& cp = s.converters[c];
    const std::size_t p = ports.converter_port(c);
    const double delta = x(static_cast<Eigen::Index>(2 * L.np + c));
    const DqCurrent i = steady_current(cp, std::abs(v[p]));
    inj[p] += cp.s_mva / s.base.s_base_mva * Complex(i.d, i.q) * unit_phasor(delta);
    r(static_cast<Eigen::Index>(2 * L.np + c)) = (v[p] * unit_phasor(-delta)).imag();
  }
  for (std::size_t m = 0; m < L.nm; ++m) {
    const auto& mp = s.motors[m];
    const std::size_t p = ports.motor_port(m);
    const double slip = x(static_cast<Eigen::Index>(2 * L.np + L.nc + m));
    const Complex y = motor_admittance_system_pu(mp, slip, s.base.s_base_mva);
    inj[p] -= v[p] * y;
    r(static_cast<Eigen::Index>(2 * L.np + L.nc + m)) =
        std::norm(v[p]) * y.real() - mp.p_mw / s.base.s_base_mva;
  }
  for (std::size_t p = 0; p < L.np; ++p) {
    Complex e = v[p] - eq.u_open(static_cast<Eigen::Index>(p));
    for (std::size_t q = 0; q < L.np; ++q)
      e -= eq.z(static_cast<Eigen::Index>(p), static_cast<Eigen::Index>(q)) * inj[q];
    r(static_cast<Eigen::Index>(2 * p)) = e.real();
    r(static_cast<Eigen::Index>(2 * p + 1)) = e.imag();
  }
  return r;
}

}  // namespace

SteadyState solve_steady_state(const Scenario& s, PortNetwork& ports) {
  const Layout L{ports.size(), s.converters.size(), s.motors.size()};
  const PortEquivalent& eq = ports.equivalent(std::vector<bool>(s.faults.size(), false));
  Eigen::VectorXd x(static_cast<Eigen::Index>(L.n()));

  // Initial guess: open-circuit port voltages; each converter at its own aligned operating point
  // against the Thevenin equivalent of the others open; motors at a small slip.
  for (std::size_t p = 0; p < L.np; ++p) {
    x(2 * p) = eq.u_open(static_cast<Eigen::Index>(p)).real();
    x(2 * p + 1) = eq.u_open(static_cast<Eigen::Index>(p)).imag();
  }
  for (std::size_t c = 0; c < L.nc; ++c) {
    const auto& cp = s.converters[c];
    const auto p = static_cast<Eigen::Index>(ports.converter_port(c));
    const IdealConverter ic{
        {eq.u_open(p), eq.z(p, p)}, cp.s_mva / s.base.s_base_mva, cp.refs, cp.lvrt};
    const auto pts = aligned_points(ic);
    if (!pts.empty()) {
      x(2 * p) = pts.front().u_c.real();
      x(2 * p + 1) = pts.front().u_c.imag();
    }
    x(static_cast<Eigen::Index>(2 * L.np + c)) = std::arg(Complex(x(2 * p), x(2 * p + 1)));
  }
  for (std::size_t m = 0; m < L.nm; ++m) x(static_cast<Eigen::Index>(2 * L.np + L.nc + m)) = 0.01;

  // Damped Newton with a finite-difference Jacobian.
  Eigen::VectorXd r = residual(s, ports, eq, L, x);
  const auto n = static_cast<Eigen::Index>(L.n());
  int it = 0;
  for (; it < 100 && r.norm() > 1e-12; ++it) {
    Eigen::MatrixXd J(n, n);
    for (Eigen::Index k = 0; k < n; ++k) {
      Eigen::VectorXd xp = x;
      const double h = 1e-7 * std::max(1.0, std::fabs(x(k)));
      xp(k) += h;
      J.col(k) = (residual(s, ports, eq, L, xp) - r) / h;
    }
    const Eigen::VectorXd dx = J.fullPivLu().solve(-r);
    double lambda = 1.0;
    Eigen::VectorXd xn, rn;
    for (int ls = 0; ls < 30; ++ls, lambda /= 2.0) {
      xn = x + lambda * dx;
      for (std::size_t m = 0; m < L.nm; ++m) {  // keep slips in (0, 1]
        auto& sl = xn(static_cast<Eigen::Index>(2 * L.np + L.nc + m));
        sl = std::clamp(sl, 1e-9, 1.0);
      }
      rn = residual(s, ports, eq, L, xn);
      if (rn.norm() < r.norm()) break;
    }
    x = xn;
    r = rn;
  }
  if (!(r.norm() <= 1e-9))
    throw NumericalError(0.0,
                         fmt::format("residual {:.3g} after {} Newton iterations", r.norm(), it),
                         "no pre-fault steady state: the devices cannot all be operated in this "
                         "network (check the converter references and the motor loads)");

  SteadyState ss;
  for (std::size_t p = 0; p < L.np; ++p) ss.v_port.emplace_back(x(2 * p), x(2 * p + 1));
  for (std::size_t c = 0; c < L.nc; ++c) {
    const auto& cp = s.converters[c];
    const double u = std::abs(ss.v_port[ports.converter_port(c)]);
    ss.converter_delta.push_back(x(static_cast<Eigen::Index>(2 * L.np + c)));
    ss.converter_i.push_back(steady_current(cp, u));
    ss.converter_lvrt.push_back(cp.lvrt.strategy != LvrtStrategy::kNone && u < cp.lvrt.u_low_pu);
  }
  for (std::size_t m = 0; m < L.nm; ++m) {
    const auto& mp = s.motors[m];
    const double slip = x(static_cast<Eigen::Index>(2 * L.np + L.nc + m));
    if (slip >= motor_pull_out_slip(mp))
      throw NumericalError(0.0,
                           fmt::format("motor '{}' slip {:.4f} beyond pull-out {:.4f}", mp.name,
                                       slip, motor_pull_out_slip(mp)),
                           "no stable pre-fault steady state for the motor: its load exceeds what "
                           "the network voltage can carry");
    const double te =
        motor_electrical_torque_pu(mp, slip, std::abs(ss.v_port[ports.motor_port(m)]));
    ss.motor_slip.push_back(slip);
    ss.motor_t0.push_back(te / motor_mechanical_torque_pu(mp, 1.0, slip));
  }
  return ss;
}

}  // namespace ibrsim
