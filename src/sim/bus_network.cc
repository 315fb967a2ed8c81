#include "sim/bus_network.h"

#include <algorithm>
#include <cmath>
#include <tuple>

#include <fmt/format.h>
#include <Eigen/Dense>
#include <Eigen/SparseLU>

#include "core/error.h"
#include "network/thevenin.h"
#include "sim/ports.h"

namespace ibrsim {

namespace {

// Y with the buses from `n` on (an open conductor's internal node, which no device or source
// touches) eliminated exactly: Y_AA − Y_AB·Y_BB⁻¹·Y_BA.
Eigen::SparseMatrix<Complex> eliminate_internal_buses(const Eigen::SparseMatrix<Complex>& y,
                                                      std::size_t n) {
  const auto nn = static_cast<Eigen::Index>(n), k = y.rows() - nn;
  if (k == 0) return y;
  Eigen::MatrixXcd ybb = Eigen::MatrixXcd::Zero(k, k);
  std::vector<std::tuple<Eigen::Index, Eigen::Index, Complex>> ab, ba;  // (A row, B col), (B, A)
  std::vector<Eigen::Triplet<Complex>> t;
  for (Eigen::Index c = 0; c < y.outerSize(); ++c)
    for (Eigen::SparseMatrix<Complex>::InnerIterator e(y, c); e; ++e) {
      const Eigen::Index r = e.row();
      if (r < nn && c < nn)
        t.emplace_back(r, c, e.value());
      else if (r >= nn && c >= nn)
        ybb(r - nn, c - nn) = e.value();
      else if (r < nn)
        ab.emplace_back(r, c - nn, e.value());
      else
        ba.emplace_back(r - nn, c, e.value());
    }
  const Eigen::PartialPivLU<Eigen::MatrixXcd> lu(ybb);
  const Eigen::MatrixXcd inv = lu.inverse();
  if (!inv.allFinite())
    throw InputError({}, "", "an open conductor's break leaves its branch end without a path");
  for (const auto& [r, i, yri] : ab)
    for (const auto& [j, c, yjc] : ba) t.emplace_back(r, c, -yri * inv(i, j) * yjc);
  Eigen::SparseMatrix<Complex> out(nn, nn);
  out.setFromTriplets(t.begin(), t.end());
  out.makeCompressed();
  return out;
}

// `n`: the scenario's buses (a topology's network may have internal buses after them).
BusTopology build(const Network& net, const std::vector<Shunt>& extra, std::size_t n) {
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

  const Eigen::SparseMatrix<Complex> y = eliminate_internal_buses(admittance_matrix(net, extra), n);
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
  BusTopology top =
      build_topology(*scenario_, t, [&](const Network& net, const std::vector<Shunt>& extra) {
        return build(net, extra, scenario_->network.buses.size());
      });
  top.unbalanced = std::move(t.unbalanced);
  top.unbalanced_fault = t.unbalanced_fault;
  return cache_.emplace(key, std::move(top)).first->second;
}

}  // namespace ibrsim
