#include "sim/steady_state.h"

#include <cmath>

#include <fmt/format.h>
#include <Eigen/Dense>
#include <Eigen/SparseLU>

#include "core/error.h"

namespace ibrsim {

namespace {

struct Layout {
  std::size_t np;
  std::vector<std::size_t> offset;  // of each device's unknowns
  std::size_t n;
};

Eigen::VectorXd residual(const DeviceSet& d, PortNetwork& ports, const PortEquivalent& eq,
                         const Layout& L, const Eigen::VectorXd& x) {
  Eigen::VectorXd r(static_cast<Eigen::Index>(L.n));
  std::vector<Complex> v(L.np), inj(L.np, 0.0);
  for (std::size_t p = 0; p < L.np; ++p) v[p] = {x(2 * p), x(2 * p + 1)};
  for (std::size_t i = 0; i < d.all.size(); ++i) {
    const std::size_t p = ports.port_of_device(i);
    const auto o = static_cast<Eigen::Index>(L.offset[i]);
    inj[p] += d.all[i]->steady_equations(v[p], x.data() + o, r.data() + o);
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

SteadyState solve_steady_state(DeviceSet& d, PortNetwork& ports) {
  Layout L{ports.size(), {}, 2 * ports.size()};
  for (const auto& dev : d.all) {
    L.offset.push_back(L.n);
    L.n += static_cast<std::size_t>(dev->steady_size());
  }
  const PortEquivalent& eq = ports.pre_fault();
  const auto n = static_cast<Eigen::Index>(L.n);
  Eigen::VectorXd x(n);

  // Initial guess: open-circuit port voltages; each device's own guess against the network seen
  // from its bus with the others open (a converter at its aligned operating point, which also
  // sets the port voltage).
  for (std::size_t p = 0; p < L.np; ++p) {
    x(2 * p) = eq.u_open(static_cast<Eigen::Index>(p)).real();
    x(2 * p + 1) = eq.u_open(static_cast<Eigen::Index>(p)).imag();
  }
  // A run initialised from a power flow starts from its voltages: each device's guess against
  // its bus held at the solved voltage.
  const std::vector<Complex>& v_start = ports.scenario().bus_voltage_start;
  for (std::size_t i = 0; i < d.all.size(); ++i) {
    const auto p = static_cast<Eigen::Index>(ports.port_of_device(i));
    Thevenin alone{eq.u_open(p), eq.z(p, p)};
    if (!v_start.empty()) {
      alone = {v_start[ports.bus_of_port(static_cast<std::size_t>(p))], Complex(0.0, 0.0)};
      x(2 * p) = alone.u_pu.real();
      x(2 * p + 1) = alone.u_pu.imag();
    }
    Complex v_guess;
    if (d.all[i]->steady_guess(alone, x.data() + static_cast<Eigen::Index>(L.offset[i]),
                               &v_guess)) {
      x(2 * p) = v_guess.real();
      x(2 * p + 1) = v_guess.imag();
    }
  }

  // Damped Newton with a finite-difference Jacobian.
  auto limit = [&](Eigen::VectorXd& xx) {
    for (std::size_t i = 0; i < d.all.size(); ++i)
      d.all[i]->steady_limit(xx.data() + static_cast<Eigen::Index>(L.offset[i]));
  };
  Eigen::VectorXd r = residual(d, ports, eq, L, x);
  int it = 0;
  for (; it < 100 && r.norm() > 1e-12; ++it) {
    Eigen::MatrixXd J(n, n);
    for (Eigen::Index k = 0; k < n; ++k) {
      Eigen::VectorXd xp = x;
      const double h = 1e-7 * std::max(1.0, std::fabs(x(k)));
      xp(k) += h;
      J.col(k) = (residual(d, ports, eq, L, xp) - r) / h;
    }
    const Eigen::VectorXd dx = J.fullPivLu().solve(-r);
    double lambda = 1.0;
    Eigen::VectorXd xn, rn;
    for (int ls = 0; ls < 30; ++ls, lambda /= 2.0) {
      xn = x + lambda * dx;
      limit(xn);
      rn = residual(d, ports, eq, L, xn);
      if (rn.norm() < r.norm()) break;
    }
    x = xn;
    r = rn;
  }
  if (!(r.norm() <= 1e-9))
    throw NumericalError(0.0,
                         fmt::format("residual {:.3g} after {} Newton iterations", r.norm(), it),
                         "no pre-fault steady state: the devices cannot all be operated in this "
                         "network (check the converter references and the motor loads)",
                         NumericalError::Kind::kNoSolution);

  SteadyState ss;
  for (std::size_t p = 0; p < L.np; ++p) ss.v_port.emplace_back(x(2 * p), x(2 * p + 1));
  for (std::size_t i = 0; i < d.all.size(); ++i) {
    const auto o = static_cast<Eigen::Index>(L.offset[i]);
    ss.x.emplace_back(x.data() + o, x.data() + o + d.all[i]->steady_size());
    d.all[i]->set_operating_point(ss.v_port[ports.port_of_device(i)], ss.x.back().data());
  }
  return ss;
}

Eigen::VectorXcd network_phasors(const Scenario& s, const DeviceSet& d) {
  const Network& net = s.network;
  const auto nb = static_cast<Eigen::Index>(net.buses.size());
  Eigen::SparseMatrix<Complex> y_full = admittance_matrix(net);
  Eigen::VectorXcd inj = Eigen::VectorXcd::Zero(nb);
  for (const auto& src : net.sources) {
    const auto b = static_cast<Eigen::Index>(src.bus);
    if (std::abs(src.z_pu) > kZeroImpedancePu) {
      inj(b) += src.u_pu / src.z_pu;
    } else {  // an ideal source stands behind kIdealSourceR_pu here (it is not in Y)
      inj(b) += src.u_pu / kIdealSourceR_pu;
      y_full.coeffRef(b, b) += 1.0 / kIdealSourceR_pu;
    }
  }
  for (const auto& dev : d.all)
    inj(static_cast<Eigen::Index>(dev->bus())) += dev->operating_injection();
  Eigen::SparseLU<Eigen::SparseMatrix<Complex>, Eigen::COLAMDOrdering<int>> lu(y_full);
  IBRSIM_CHECK(lu.info() == Eigen::Success, "the reduced network was solvable, the full one not");
  return lu.solve(inj);
}

}  // namespace ibrsim
