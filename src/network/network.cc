#include "network/network.h"

#include <algorithm>

#include <cmath>

namespace ibrsim {

std::optional<std::size_t> Network::find_bus(const std::string& name) const {
  for (std::size_t i = 0; i < buses.size(); ++i)
    if (buses[i].name == name) return i;
  return std::nullopt;
}

std::size_t Network::add_bus(const std::string& name) {
  if (auto i = find_bus(name)) return *i;
  buses.push_back({name});
  return buses.size() - 1;
}

std::vector<std::string> Network::bus_names() const {
  std::vector<std::string> out;
  for (const auto& b : buses) out.push_back(b.name);
  return out;
}

Network without_branches(const Network& net, const std::vector<std::size_t>& open) {
  Network out = net;
  out.branches.clear();
  for (std::size_t b = 0; b < net.branches.size(); ++b)
    if (std::find(open.begin(), open.end(), b) == open.end())
      out.branches.push_back(net.branches[b]);
  return out;
}

std::vector<std::vector<std::size_t>> islands(const Network& net) {
  const std::size_t n = net.buses.size();
  std::vector<std::size_t> parent(n);
  for (std::size_t i = 0; i < n; ++i) parent[i] = i;
  auto find = [&](std::size_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& br : net.branches) parent[find(br.from)] = find(br.to);
  std::vector<std::vector<std::size_t>> groups;
  std::vector<long> group_of(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t r = find(i);
    if (group_of[r] < 0) {
      group_of[r] = static_cast<long>(groups.size());
      groups.emplace_back();
    }
    groups[static_cast<std::size_t>(group_of[r])].push_back(i);
  }
  return groups;
}

BranchAdmittance branch_admittance(const Branch& br) {
  const Complex ys = 1.0 / br.z_pu;
  const Complex yss = ys + Complex(0.0, br.b_pu / 2.0);
  if (!has_tap(br)) return {yss, -ys, -ys, yss};
  const Complex tau = std::polar(br.tap_ratio, deg_to_rad(positive_sequence_shift_deg(br)));
  return {yss / (br.tap_ratio * br.tap_ratio), -ys / std::conj(tau), -ys / tau, yss};
}

Eigen::SparseMatrix<Complex> admittance_matrix(const Network& net,
                                               const std::vector<Shunt>& extra) {
  const auto n = static_cast<Eigen::Index>(net.buses.size());
  std::vector<Eigen::Triplet<Complex>> t;
  t.reserve(4 * net.branches.size() + net.shunts.size() + extra.size() + net.sources.size());
  for (const auto& br : net.branches) {
    const auto f = static_cast<Eigen::Index>(br.from), k = static_cast<Eigen::Index>(br.to);
    const BranchAdmittance y = branch_admittance(br);
    t.emplace_back(f, f, y.ff);
    t.emplace_back(f, k, y.ft);
    t.emplace_back(k, f, y.tf);
    t.emplace_back(k, k, y.tt);
  }
  auto add_shunt = [&](const Shunt& sh) {
    if (std::abs(sh.z_pu) > kZeroImpedancePu) {
      const auto b = static_cast<Eigen::Index>(sh.bus);
      t.emplace_back(b, b, 1.0 / sh.z_pu);
    }
  };
  for (const auto& sh : net.shunts) add_shunt(sh);
  for (const auto& sh : extra) add_shunt(sh);
  for (const auto& src : net.sources) {
    if (std::abs(src.z_pu) > kZeroImpedancePu) {
      const auto b = static_cast<Eigen::Index>(src.bus);
      t.emplace_back(b, b, 1.0 / src.z_pu);
    }
  }
  Eigen::SparseMatrix<Complex> y(n, n);
  y.setFromTriplets(t.begin(), t.end());  // duplicates are summed
  y.makeCompressed();
  return y;
}

}  // namespace ibrsim
