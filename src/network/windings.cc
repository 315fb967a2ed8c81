#include "network/windings.h"

#include <array>
#include <utility>

namespace ibrsim {

namespace {
using W = Winding;
const std::array<std::pair<const char*, WindingConnection>, 7> kConnections{{
    {"YNyn0", {W::kGroundedWye, W::kGroundedWye, 0}},
    {"YNd1", {W::kGroundedWye, W::kDelta, 1}},
    {"YNd11", {W::kGroundedWye, W::kDelta, 11}},
    {"Dyn1", {W::kDelta, W::kGroundedWye, 1}},
    {"Dyn11", {W::kDelta, W::kGroundedWye, 11}},
    {"Yy0", {W::kWye, W::kWye, 0}},
    {"Dd0", {W::kDelta, W::kDelta, 0}},
}};
}  // namespace

const std::vector<std::string>& winding_connection_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const auto& [name, c] : kConnections) n.emplace_back(name);
    return n;
  }();
  return names;
}

std::optional<WindingConnection> parse_winding_connection(const std::string& name) {
  for (const auto& [n, c] : kConnections)
    if (name == n) return c;
  return std::nullopt;
}

std::string winding_connection_name(const WindingConnection& c) {
  for (const auto& [n, k] : kConnections)
    if (k == c) return n;
  return "?";
}

}  // namespace ibrsim
