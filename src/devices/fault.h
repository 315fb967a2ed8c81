// A shunt fault at a bus (SPEC.md §2, §2b), applied at start_s for duration_s: the three-phase
// fault to ground of the paper (type "abc"), or an unbalanced one (line to ground, line to line,
// two lines to ground). Each faulted phase joins the fault point through z_pu; a grounded type's
// fault point goes to ground through z_ground_pu, a line-to-line fault's floats (so 2·z_pu lies
// between its two phases).
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "core/complex.h"
#include "core/error.h"
#include "network/network.h"

namespace ibrsim {

enum class FaultType { kAbc, kAg, kBg, kCg, kAb, kBc, kCa, kAbg, kBcg, kCag };

// The names of `[fault.NAME] type`, in FaultType's order.
inline constexpr std::array<std::string_view, 10> kFaultTypeNames = {
    "abc", "ag", "bg", "cg", "ab", "bc", "ca", "abg", "bcg", "cag"};

struct FaultParams {
  std::string name;
  std::size_t bus = 0;
  FaultType type = FaultType::kAbc;
  Complex z_pu;              // Z_f in each faulted phase, system base; 0 = bolted
  Complex z_ground_pu{0.0};  // Z_g from the fault point to ground (grounded types)
  double start_s = 0.1;
  double duration_s = 0.1;
  // Branches (indices into Network::branches) that the protection opens, at both ends, when the
  // fault clears; they stay open. Empty: the fault clears by itself (the paper's cases).
  std::vector<std::size_t> trip_branches;
  // EMT engine: each phase of the fault (and of the breakers it trips) opens at its current's
  // next zero after the clearing instant (a fault arc, a breaker), or at the instant itself.
  bool emt_interrupt_at_current_zero = true;
  // Where `type` was written (or the fault's table): for the refusals of require_balanced.
  InputLocation type_where;

  double clearing_s() const { return start_s + duration_s; }
  bool balanced() const { return type == FaultType::kAbc; }
  // The three-phase fault as the phasor model sees it: Z_f in each phase to a grounded common
  // point (no zero-sequence current flows, so Z_g does not enter). Only for balanced faults.
  Shunt as_shunt() const { return {"fault " + name, bus, z_pu}; }
  std::string_view type_name() const { return kFaultTypeNames[static_cast<std::size_t>(type)]; }
  // Which phases (a, b, c) the fault touches.
  std::array<bool, 3> phases() const {
    switch (type) {
      case FaultType::kAg:
        return {true, false, false};
      case FaultType::kBg:
        return {false, true, false};
      case FaultType::kCg:
        return {false, false, true};
      case FaultType::kAb:
      case FaultType::kAbg:
        return {true, true, false};
      case FaultType::kBc:
      case FaultType::kBcg:
        return {false, true, true};
      case FaultType::kCa:
      case FaultType::kCag:
        return {true, false, true};
      case FaultType::kAbc:
        break;
    }
    return {true, true, true};
  }
  // Whether the fault point is grounded (every type but line to line).
  bool grounded() const {
    return type != FaultType::kAb && type != FaultType::kBc && type != FaultType::kCa;
  }
};

// What a type is, in words ("line-to-ground").
inline std::string_view fault_type_words(FaultType type) {
  switch (type) {
    case FaultType::kAbc:
      return "three-phase";
    case FaultType::kAg:
    case FaultType::kBg:
    case FaultType::kCg:
      return "line-to-ground";
    case FaultType::kAb:
    case FaultType::kBc:
    case FaultType::kCa:
      return "line-to-line";
    default:
      return "two-lines-to-ground";
  }
}

// Refuses (InputError, exit 2, on fault.NAME.type) an unbalanced fault in `what`, an engine or
// an analysis that sees a fault as the balanced shunt of as_shunt(), named with its verb ("the
// RMS engine solves"): only the EMT engine represents the phases today.
inline void require_balanced(const FaultParams& f, std::string_view what) {
  if (f.balanced()) return;
  throw InputError(f.type_where, "fault." + f.name + ".type",
                   std::string(what) + " balanced faults only until the sequence networks " +
                       "land (issue #26): fault '" + f.name + "' is a " +
                       std::string(fault_type_words(f.type)) + " fault (type = \"" +
                       std::string(f.type_name()) +
                       "\"); use type = \"abc\", or simulate it with --engine emt");
}
inline void require_balanced(const std::vector<FaultParams>& faults, std::string_view what) {
  for (const FaultParams& f : faults) require_balanced(f, what);
}

}  // namespace ibrsim
