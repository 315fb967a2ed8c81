#include "network/thevenin.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <Eigen/SparseLU>

#include <fmt/format.h>

#include "core/error.h"

namespace ibrsim {

std::map<std::size_t, Complex> fixed_bus_voltages(const Network& net,
                                                  const std::vector<Shunt>& extra) {
  std::map<std::size_t, Complex> fixed;
  auto fix = [&](std::size_t bus, Complex v, const std::string& what) {
    auto [it, inserted] = fixed.emplace(bus, v);
    if (!inserted && std::abs(it->second - v) > 1e-12)
      throw InputError({}, "",
                       fmt::format("bus '{}' is fixed to two different voltages ({} conflicts)",
                                   net.buses[bus].name, what));
  };
  for (const auto& src : net.sources)
    if (std::abs(src.z_pu) <= kZeroImpedancePu) fix(src.bus, src.u_pu, "source " + src.name);
  for (const auto& s : net.shunts)
    if (std::abs(s.z_pu) <= kZeroImpedancePu) fix(s.bus, 0.0, "shunt " + s.name);
  for (const auto& s : extra)
    if (std::abs(s.z_pu) <= kZeroImpedancePu) fix(s.bus, 0.0, "shunt " + s.name);
  return fixed;
}

PortEquivalent reduce_to_ports(const Network& net, const std::vector<std::size_t>& ports,
                               const std::vector<Shunt>& extra) {
  const std::size_t n = net.buses.size();
  const std::map<std::size_t, Complex> fixed = fixed_bus_voltages(net, extra);

  std::vector<Eigen::Index> free_index(n, -1);
  std::vector<std::size_t> free_buses;
  for (std::size_t i = 0; i < n; ++i)
    if (!fixed.count(i)) {
      free_index[i] = static_cast<Eigen::Index>(free_buses.size());
      free_buses.push_back(i);
    }

  const Eigen::SparseMatrix<Complex> y = admittance_matrix(net, extra);
  // Norton injections of the non-ideal sources.
  Eigen::VectorXcd i_src = Eigen::VectorXcd::Zero(static_cast<Eigen::Index>(n));
  for (const auto& src : net.sources)
    if (std::abs(src.z_pu) > kZeroImpedancePu)
      i_src(static_cast<Eigen::Index>(src.bus)) += src.u_pu / src.z_pu;

  const auto nf = static_cast<Eigen::Index>(free_buses.size());
  const auto np = static_cast<Eigen::Index>(ports.size());
  PortEquivalent eq;
  eq.u_open = Eigen::VectorXcd::Zero(np);
  eq.z = Eigen::MatrixXcd::Zero(np, np);

  if (nf > 0) {
    // Y_ff (sparse) and the right-hand side I_src − Y_fx·V_fixed, from Y's nonzeros.
    std::vector<Eigen::Triplet<Complex>> t;
    t.reserve(static_cast<std::size_t>(y.nonZeros()));
    Eigen::VectorXcd rhs(nf);
    for (Eigen::Index a = 0; a < nf; ++a)
      rhs(a) = i_src(static_cast<Eigen::Index>(free_buses[static_cast<std::size_t>(a)]));
    for (Eigen::Index col = 0; col < y.outerSize(); ++col) {
      const Eigen::Index fc = free_index[static_cast<std::size_t>(col)];
      const auto fixed_it = fc < 0 ? fixed.find(static_cast<std::size_t>(col)) : fixed.end();
      for (Eigen::SparseMatrix<Complex>::InnerIterator e(y, col); e; ++e) {
        const Eigen::Index fr = free_index[static_cast<std::size_t>(e.row())];
        if (fr < 0) continue;
        if (fc >= 0)
          t.emplace_back(fr, fc, e.value());
        else
          rhs(fr) -= e.value() * fixed_it->second;
      }
    }
    Eigen::SparseMatrix<Complex> y_ff(nf, nf);
    y_ff.setFromTriplets(t.begin(), t.end());
    y_ff.makeCompressed();
    Eigen::SparseLU<Eigen::SparseMatrix<Complex>, Eigen::COLAMDOrdering<int>> lu;
    lu.compute(y_ff);
    const auto singular = [] {
      return InputError({}, "",
                        "the network is singular: some bus has no path to a source or to ground");
    };
    if (lu.info() != Eigen::Success) throw singular();
    const Eigen::VectorXcd v_free = lu.solve(rhs);
    Eigen::MatrixXcd e = Eigen::MatrixXcd::Zero(nf, np);
    for (Eigen::Index p = 0; p < np; ++p) {
      const Eigen::Index fi = free_index[ports[static_cast<std::size_t>(p)]];
      if (fi >= 0) e(fi, p) = 1.0;
    }
    // No ports, no columns: Eigen's supernodal solve reads a first column that a zero-column
    // right-hand side does not have (an assertion in Debug, an out-of-bounds read in Release).
    const Eigen::MatrixXcd z_cols = np > 0 ? Eigen::MatrixXcd(lu.solve(e)) : e;
    // A pivot that is zero only to rounding (an island floating without ground) passes the
    // factorisation: the solution then does not solve the equations, or is not finite.
    const double scale = std::max(1.0, rhs.cwiseAbs().maxCoeff());
    if (!v_free.allFinite() || !z_cols.allFinite() ||
        (y_ff * v_free - rhs).cwiseAbs().maxCoeff() > 1e-8 * scale ||
        (np > 0 && (y_ff * z_cols - e).cwiseAbs().maxCoeff() > 1e-8))  // no ports: no columns
      throw singular();
    for (Eigen::Index p = 0; p < np; ++p) {
      const Eigen::Index fi = free_index[ports[static_cast<std::size_t>(p)]];
      if (fi < 0) continue;  // fixed bus: Z row stays zero
      eq.u_open(p) = v_free(fi);
      for (Eigen::Index q = 0; q < np; ++q) eq.z(p, q) = z_cols(fi, q);
    }
  }
  for (Eigen::Index p = 0; p < np; ++p) {
    auto it = fixed.find(ports[static_cast<std::size_t>(p)]);
    if (it != fixed.end()) eq.u_open(p) = it->second;
  }
  return eq;
}

Thevenin thevenin_at(const Network& net, std::size_t bus, const std::vector<Shunt>& extra) {
  const PortEquivalent eq = reduce_to_ports(net, {bus}, extra);
  return {eq.u_open(0), eq.z(0, 0)};
}

}  // namespace ibrsim
