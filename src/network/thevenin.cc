#include "network/thevenin.h"

#include <cmath>
#include <map>

#include <fmt/format.h>

#include "core/error.h"

namespace ibrsim {

PortEquivalent reduce_to_ports(const Network& net, const std::vector<std::size_t>& ports,
                               const std::vector<Shunt>& extra) {
  const std::size_t n = net.buses.size();
  // Buses whose voltage is fixed: ideal sources and bolted shunts (0 V).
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

  std::vector<Eigen::Index> free_index(n, -1);
  std::vector<std::size_t> free_buses;
  for (std::size_t i = 0; i < n; ++i)
    if (!fixed.count(i)) {
      free_index[i] = static_cast<Eigen::Index>(free_buses.size());
      free_buses.push_back(i);
    }

  const Eigen::MatrixXcd y = admittance_matrix(net, extra);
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
    Eigen::MatrixXcd y_ff(nf, nf);
    Eigen::VectorXcd rhs(nf);
    for (Eigen::Index a = 0; a < nf; ++a) {
      const auto ia = static_cast<Eigen::Index>(free_buses[static_cast<std::size_t>(a)]);
      rhs(a) = i_src(ia);
      for (Eigen::Index b = 0; b < nf; ++b)
        y_ff(a, b) = y(ia, static_cast<Eigen::Index>(free_buses[static_cast<std::size_t>(b)]));
      for (const auto& [bus, v] : fixed) rhs(a) -= y(ia, static_cast<Eigen::Index>(bus)) * v;
    }
    Eigen::FullPivLU<Eigen::MatrixXcd> lu(y_ff);
    if (!lu.isInvertible())
      throw InputError({}, "",
                       "the network is singular: some bus has no path to a source or to ground");
    const Eigen::VectorXcd v_free = lu.solve(rhs);
    Eigen::MatrixXcd e = Eigen::MatrixXcd::Zero(nf, np);
    for (Eigen::Index p = 0; p < np; ++p) {
      const Eigen::Index fi = free_index[ports[static_cast<std::size_t>(p)]];
      if (fi >= 0) e(fi, p) = 1.0;
    }
    const Eigen::MatrixXcd z_cols = lu.solve(e);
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
