#include "sim/bus_network.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <Eigen/SparseLU>

#include "core/error.h"
#include "network/thevenin.h"
#include "sim/ports.h"

namespace ibrsim {

namespace {

BusTopology build(const Network& net, const std::vector<Shunt>& extra) {
  const std::size_t n = net.buses.size();
  BusTopology top;
  top.fixed.assign(n, false);
  top.v_fixed.assign(n, 0.0);
  top.i_src.assign(n, 0.0);
  for (const auto& [bus, v] : fixed_bus_voltages(net, extra)) {
    top.fixed[bus] = true;
    top.v_fixed[bus] = v;
  }
  for (const auto& src : net.sources)
    if (std::abs(src.z_pu) > kZeroImpedancePu && !top.fixed[src.bus])
      top.i_src[src.bus] += src.u_pu / src.z_pu;

  const Eigen::SparseMatrix<Complex> y = admittance_matrix(net, extra);
  std::vector<Eigen::Triplet<Complex>> t, m;  // Y without the fixed rows; the solvable matrix
  t.reserve(static_cast<std::size_t>(y.nonZeros()));
  m.reserve(static_cast<std::size_t>(y.nonZeros()) + n);
  for (Eigen::Index col = 0; col < y.outerSize(); ++col)
    for (Eigen::SparseMatrix<Complex>::InnerIterator e(y, col); e; ++e) {
      if (top.fixed[static_cast<std::size_t>(e.row())]) continue;
      t.emplace_back(e.row(), col, e.value());
      m.emplace_back(e.row(), col, e.value());
    }
  const auto nn = static_cast<Eigen::Index>(n);
  top.y.resize(nn, nn);
  top.y.setFromTriplets(t.begin(), t.end());
  top.y.makeCompressed();
  top.row_scale.assign(n, 1.0);
  for (std::size_t b = 0; b < n; ++b)
    if (!top.fixed[b])
      top.row_scale[b] = 1.0 / std::max(1.0, std::abs(top.y.coeff(static_cast<Eigen::Index>(b),
                                                                  static_cast<Eigen::Index>(b))));

  // The open-circuit voltages, which also prove the topology solvable.
  Eigen::VectorXcd rhs(nn);
  for (std::size_t b = 0; b < n; ++b) {
    const auto i = static_cast<Eigen::Index>(b);
    if (top.fixed[b]) m.emplace_back(i, i, 1.0);
    rhs(i) = top.fixed[b] ? top.v_fixed[b] : top.i_src[b];
  }
  Eigen::SparseMatrix<Complex> a(nn, nn);
  a.setFromTriplets(m.begin(), m.end());
  a.makeCompressed();
  const auto singular = [] {
    return InputError({}, "",
                      "the network is singular: some bus has no path to a source or to ground");
  };
  Eigen::SparseLU<Eigen::SparseMatrix<Complex>, Eigen::COLAMDOrdering<int>> lu;
  lu.compute(a);
  if (lu.info() != Eigen::Success) throw singular();
  const Eigen::VectorXcd v = lu.solve(rhs);
  // A pivot that is zero only to rounding (an island floating without ground) passes the
  // factorisation: the solution then does not solve the equations, or is not finite.
  const double scale = std::max(1.0, rhs.cwiseAbs().maxCoeff());
  if (!v.allFinite() || (a * v - rhs).cwiseAbs().maxCoeff() > 1e-8 * scale) throw singular();
  top.v_open.assign(v.data(), v.data() + nn);
  return top;
}

}  // namespace

BusNetwork::BusNetwork(const Scenario& s)
    : scenario_(&s), fault_count_(s.faults.size()), neighbours_(s.network.buses.size()) {
  for (std::size_t b = 0; b < neighbours_.size(); ++b) neighbours_[b].push_back(b);
  for (const auto& br : s.network.branches) {
    neighbours_[br.from].push_back(br.to);
    neighbours_[br.to].push_back(br.from);
  }
  for (auto& nb : neighbours_) {
    std::sort(nb.begin(), nb.end());
    nb.erase(std::unique(nb.begin(), nb.end()), nb.end());
  }
}

const BusTopology& BusNetwork::topology(const std::vector<bool>& active,
                                        const std::vector<bool>& tripped) {
  std::vector<bool> trip = tripped;
  trip.resize(fault_count_, false);
  const auto key = std::pair{active, trip};
  auto it = cache_.find(key);
  if (it != cache_.end()) return it->second;
  FaultedTopology t = faulted_topology(*scenario_, active, trip, seq_ ? &*seq_ : nullptr);
  BusTopology top = build_topology(*scenario_, t, build);
  top.unbalanced = std::move(t.unbalanced);
  top.unbalanced_fault = t.unbalanced_fault;
  return cache_.emplace(key, std::move(top)).first->second;
}

}  // namespace ibrsim
