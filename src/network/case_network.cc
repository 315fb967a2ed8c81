#include "network/case_network.h"

#include <fmt/format.h>

namespace ibrsim {

std::string case_branch_name(const PowerSystemCase& c, std::size_t k) {
  const PfBranch& br = c.branches[k];
  auto parallel = [&](const PfBranch& x) {
    return (x.from == br.from && x.to == br.to) || (x.from == br.to && x.to == br.from);
  };
  std::size_t count = 0, ordinal = 0;
  for (std::size_t i = 0; i < c.branches.size(); ++i)
    if (parallel(c.branches[i])) {
      ++count;
      if (i == k) ordinal = count;
    }
  std::string name = fmt::format("{}-{}", c.buses[br.from].id, c.buses[br.to].id);
  if (count > 1) name += fmt::format("-{}", ordinal);
  return name;
}

Network network_of_case(const PowerSystemCase& c) {
  Network net;
  for (const auto& b : c.buses) net.add_bus(std::to_string(b.id));
  for (std::size_t k = 0; k < c.branches.size(); ++k) {
    const PfBranch& pb = c.branches[k];
    if (!pb.in_service || c.buses[pb.from].type == PfBusType::kIsolated ||
        c.buses[pb.to].type == PfBusType::kIsolated)
      continue;
    Branch br;
    br.name = case_branch_name(c, k);
    br.from = pb.from;
    br.to = pb.to;
    br.z_pu = Complex(pb.r_pu, pb.x_pu);
    br.b_pu = pb.b_pu;
    br.tap_ratio = pb.ratio == 0.0 ? 1.0 : pb.ratio;  // MATPOWER's 0: a line
    br.shift_deg = pb.shift_deg;
    net.branches.push_back(br);
  }
  for (std::size_t i = 0; i < c.buses.size(); ++i) {
    const PfBus& b = c.buses[i];
    // G_s MW consumed and B_s MVAr injected at 1 pu: the admittance (G_s + j·B_s)/S_base.
    const Complex y(b.gs_mw / c.base_mva, b.bs_mvar / c.base_mva);
    if (std::abs(y) > 0.0 && b.type != PfBusType::kIsolated)
      net.shunts.push_back({fmt::format("shunt-{}", b.id), i, 1.0 / y});
  }
  return net;
}

}  // namespace ibrsim
