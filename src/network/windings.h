// A two-winding transformer's connection in IEC 60076-1 notation (docs/MODEL.md §16,
// "Transformer windings and connections"): the from-bus winding (upper case: YN, Y, D), the
// to-bus winding (lower case: yn, y, d) and the clock number N, the to side's positive-sequence
// voltage lagging the from side's by N·30° (YNd1: 30° behind, YNd11: 30° ahead). A grounded wye
// (N, n) has its neutral to ground through the branch's z_ground_pu; a wye without N floats.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace ibrsim {

enum class Winding { kGroundedWye, kWye, kDelta };

struct WindingConnection {
  Winding from = Winding::kGroundedWye;
  Winding to = Winding::kGroundedWye;
  int clock = 0;  // 0..11: the to side lags by clock·30°
  bool operator==(const WindingConnection&) const = default;
};

// The connections a scenario may name, in the order of the error messages: YNyn0 (the
// default), YNd1, YNd11, Dyn1, Dyn11, Yy0, Dd0.
const std::vector<std::string>& winding_connection_names();
std::optional<WindingConnection> parse_winding_connection(const std::string& name);
std::string winding_connection_name(const WindingConnection& c);

// The from-end phase shift in degrees that the clock number adds to the positive sequence
// (N·30°, as MATPOWER's SHIFT: V_from leads the secondary by it); the negative sequence takes
// the opposite.
inline double clock_shift_deg(const WindingConnection& c) {
  return 30.0 * c.clock;
}

}  // namespace ibrsim
