#include "sim/steady_state.h"

#include <cmath>

#include <fmt/format.h>
#include <Eigen/Dense>
#include <Eigen/KLUSupport>
#include <Eigen/SparseLU>

#include "core/error.h"
#include "network/thevenin.h"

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

// Damped Newton from x: the step from `step` (empty: none), halved up to 30 times until the
// residual falls, until the residual is below 1e-12 or after 100 iterations. Where no halving
// helps: with `stop_without_progress` the iteration ends there (the sparse form's rounding
// floor), else it takes the last halving anyway (the ports' form, as it always has). Throws
// NumericalError when the residual stays above 1e-9.
template <class Residual, class Step, class Limit>
void damped_newton(Eigen::VectorXd& x, const Residual& residual, const Step& step,
                   const Limit& limit, bool stop_without_progress) {
  Eigen::VectorXd r = residual(x);
  int it = 0;
  for (; it < 100 && r.norm() > 1e-12; ++it) {
    const Eigen::VectorXd dx = step(x, r);
    if (dx.size() != x.size()) break;
    double lambda = 1.0;
    Eigen::VectorXd xn, rn;
    for (int ls = 0; ls < 30; ++ls, lambda /= 2.0) {
      xn = x + lambda * dx;
      limit(xn);
      rn = residual(xn);
      if (rn.norm() < r.norm()) break;
    }
    if (stop_without_progress && !(rn.norm() < r.norm())) break;
    x = xn;
    r = rn;
  }
  if (!(r.norm() <= 1e-9))
    throw NumericalError(0.0,
                         fmt::format("residual {:.3g} after {} Newton iterations", r.norm(), it),
                         "no pre-fault steady state: the devices cannot all be operated in this "
                         "network (check the converter references and the motor loads)",
                         NumericalError::Kind::kNoSolution);
}

// The solution x (two unknowns per node, then each device's from offset[i]) as the steady state,
// every device's operating point fixed.
template <class NodeOf>
SteadyState operating_point(DeviceSet& d, const Eigen::VectorXd& x, std::size_t nodes,
                            const std::vector<std::size_t>& offset, const NodeOf& node_of) {
  SteadyState ss;
  for (std::size_t p = 0; p < nodes; ++p) ss.v_node.emplace_back(x(2 * p), x(2 * p + 1));
  for (std::size_t i = 0; i < d.all.size(); ++i) {
    const auto o = static_cast<Eigen::Index>(offset[i]);
    ss.x.emplace_back(x.data() + o, x.data() + o + d.all[i]->steady_size());
    d.all[i]->set_operating_point(ss.v_node[node_of(i)], ss.x.back().data());
  }
  return ss;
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
  damped_newton(
      x, [&](const Eigen::VectorXd& xx) { return residual(d, ports, eq, L, xx); },
      [&](const Eigen::VectorXd& xx, const Eigen::VectorXd& r) -> Eigen::VectorXd {
        Eigen::MatrixXd J(n, n);
        for (Eigen::Index k = 0; k < n; ++k) {
          Eigen::VectorXd xp = xx;
          const double h = 1e-7 * std::max(1.0, std::fabs(xx(k)));
          xp(k) += h;
          J.col(k) = (residual(d, ports, eq, L, xp) - r) / h;
        }
        return J.fullPivLu().solve(-r);
      },
      limit, false);
  return operating_point(d, x, L.np, L.offset,
                         [&](std::size_t i) { return ports.port_of_device(i); });
}

namespace {

struct BusLayout {
  std::size_t nb;                   // buses: unknowns 0 … 2·nb − 1 are their voltages
  std::vector<std::size_t> offset;  // of each device's unknowns
  std::size_t n;
};

// F of the static problem on every bus: the bus rows (sim/bus_network.h), then each device's
// static equations.
Eigen::VectorXd bus_residual(const DeviceSet& d, const BusTopology& top, const BusLayout& L,
                             const Eigen::VectorXd& x) {
  Eigen::VectorXd r(static_cast<Eigen::Index>(L.n));
  std::vector<Complex> inj(L.nb, 0.0);
  for (std::size_t i = 0; i < d.all.size(); ++i) {
    const std::size_t b = d.all[i]->bus();
    const auto o = static_cast<Eigen::Index>(L.offset[i]);
    inj[b] += d.all[i]->steady_equations({x(2 * b), x(2 * b + 1)}, x.data() + o, r.data() + o);
  }
  for (std::size_t b = 0; b < L.nb; ++b) bus_row(top, b, x.data(), inj[b], r.data() + 2 * b);
  return r;
}

// The Newton matrix: Y where the bus rows meet the voltages, and, device by device, the
// partials of its equations and of its injection by forward differences of that device alone.
Eigen::SparseMatrix<double> bus_jacobian(const DeviceSet& d, const BusTopology& top,
                                         const BusLayout& L, const Eigen::VectorXd& x) {
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(4 * static_cast<std::size_t>(top.y.nonZeros()) + 2 * L.nb + 8 * L.n);
  for (std::size_t b = 0; b < L.nb; ++b) {
    const auto rb = static_cast<Eigen::Index>(2 * b);
    if (top.fixed[b]) {
      t.emplace_back(rb, rb, 1.0);
      t.emplace_back(rb + 1, rb + 1, 1.0);
      continue;
    }
    const double w = top.row_scale[b];
    for (Eigen::SparseMatrix<Complex, Eigen::RowMajor>::InnerIterator e(
             top.y, static_cast<Eigen::Index>(b));
         e; ++e) {
      const Eigen::Index c = 2 * e.col();
      const double g = e.value().real() * w, bb = e.value().imag() * w;
      t.emplace_back(rb, c, g);
      t.emplace_back(rb, c + 1, -bb);
      t.emplace_back(rb + 1, c, bb);
      t.emplace_back(rb + 1, c + 1, g);
    }
  }
  std::vector<double> xi, r0, r1;
  for (std::size_t i = 0; i < d.all.size(); ++i) {
    const Device& dev = *d.all[i];
    const std::size_t b = dev.bus();
    const auto m = static_cast<std::size_t>(dev.steady_size());
    const std::size_t o = L.offset[i];
    xi.assign(x.data() + o, x.data() + o + m);
    r0.resize(m);
    r1.resize(m);
    const Complex v0(x(2 * b), x(2 * b + 1));
    const Complex i0 = dev.steady_equations(v0, xi.data(), r0.data());
    for (std::size_t k = 0; k < m + 2; ++k) {
      Complex v = v0;
      double h = 0.0;
      Eigen::Index col = 0;
      if (k < m) {
        h = 1e-7 * std::max(1.0, std::fabs(xi[k]));
        xi[k] += h;
        col = static_cast<Eigen::Index>(o + k);
      } else if (k == m) {
        h = 1e-7 * std::max(1.0, std::fabs(v0.real()));
        v += h;
        col = static_cast<Eigen::Index>(2 * b);
      } else {
        h = 1e-7 * std::max(1.0, std::fabs(v0.imag()));
        v += Complex(0.0, h);
        col = static_cast<Eigen::Index>(2 * b + 1);
      }
      const Complex i1 = dev.steady_equations(v, xi.data(), r1.data());
      if (k < m) xi[k] = x(static_cast<Eigen::Index>(o + k));
      for (std::size_t row = 0; row < m; ++row)
        if (r1[row] != r0[row])
          t.emplace_back(static_cast<Eigen::Index>(o + row), col, (r1[row] - r0[row]) / h);
      if (top.fixed[b]) continue;
      const Complex di = (i1 - i0) * (top.row_scale[b] / h);
      t.emplace_back(static_cast<Eigen::Index>(2 * b), col, -di.real());
      t.emplace_back(static_cast<Eigen::Index>(2 * b + 1), col, -di.imag());
    }
  }
  const auto n = static_cast<Eigen::Index>(L.n);
  Eigen::SparseMatrix<double> j(n, n);
  j.setFromTriplets(t.begin(), t.end());
  j.makeCompressed();
  return j;
}

}  // namespace

SteadyState solve_steady_state(DeviceSet& d, BusNetwork& net) {
  const BusTopology& top = net.pre_fault();
  BusLayout L{net.size(), {}, 2 * net.size()};
  for (const auto& dev : d.all) {
    L.offset.push_back(L.n);
    L.n += static_cast<std::size_t>(dev->steady_size());
  }
  const auto n = static_cast<Eigen::Index>(L.n);
  Eigen::VectorXd x(n);
  // The power flow's voltages where the run has them (each device's guess against its bus held
  // there), else the open-circuit ones and each device's guess against its Thevenin equivalent.
  const std::vector<Complex>& v_start = net.scenario().bus_voltage_start;
  for (std::size_t b = 0; b < L.nb; ++b) {
    const Complex v = v_start.empty() ? top.v_open[b] : v_start[b];
    x(2 * b) = v.real();
    x(2 * b + 1) = v.imag();
  }
  for (std::size_t i = 0; i < d.all.size(); ++i) {
    const std::size_t b = d.all[i]->bus();
    const Thevenin alone = v_start.empty() ? thevenin_at(net.scenario().network, b)
                                           : Thevenin{v_start[b], Complex(0.0, 0.0)};
    Complex v_guess;
    if (d.all[i]->steady_guess(alone, x.data() + static_cast<Eigen::Index>(L.offset[i]),
                               &v_guess)) {
      x(2 * b) = v_guess.real();
      x(2 * b + 1) = v_guess.imag();
    }
  }
  auto limit = [&](Eigen::VectorXd& xx) {
    for (std::size_t i = 0; i < d.all.size(); ++i)
      d.all[i]->steady_limit(xx.data() + static_cast<Eigen::Index>(L.offset[i]));
  };
  // Damped Newton, the sparse matrix factorised by KLU.
  damped_newton(
      x, [&](const Eigen::VectorXd& xx) { return bus_residual(d, top, L, xx); },
      [&](const Eigen::VectorXd& xx, const Eigen::VectorXd& r) -> Eigen::VectorXd {
        Eigen::KLU<Eigen::SparseMatrix<double>> lu;
        lu.compute(bus_jacobian(d, top, L, xx));
        if (lu.info() != Eigen::Success) return {};
        Eigen::VectorXd dx = lu.solve(-r);
        if (!dx.allFinite()) return {};
        return dx;
      },
      limit, true);
  return operating_point(d, x, L.nb, L.offset, [&](std::size_t i) { return d.all[i]->bus(); });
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
