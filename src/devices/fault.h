// A shunt fault at a bus (SPEC.md §2, §2b), applied at start_s for duration_s: the three-phase
// fault to ground of the paper (type "abc"), or an unbalanced one (line to ground, line to line,
// two lines to ground). Each faulted phase joins the fault point through z_pu; a grounded type's
// fault point goes to ground through z_ground_pu, a line-to-line fault's floats (so 2·z_pu lies
// between its two phases). Or a series unbalance, an open conductor (types "open_a" ...
// "open_ca"): one or two poles of a branch open at its from end from start_s to the clearing,
// where they reclose (docs/MODEL.md §16, "Open conductors").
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

enum class FaultType {
  kAbc,
  kAg,
  kBg,
  kCg,
  kAb,
  kBc,
  kCa,
  kAbg,
  kBcg,
  kCag,
  kOpenA,
  kOpenB,
  kOpenC,
  kOpenAb,
  kOpenBc,
  kOpenCa
};

// The names of `[fault.NAME] type`, in FaultType's order.
inline constexpr std::array<std::string_view, 16> kFaultTypeNames = {
    "abc", "ag",  "bg",     "cg",     "ab",     "bc",      "ca",      "abg",
    "bcg", "cag", "open_a", "open_b", "open_c", "open_ab", "open_bc", "open_ca"};

// Whether a type is an open conductor (a series unbalance on a branch).
inline bool is_open_conductor(FaultType type) {
  return type >= FaultType::kOpenA;
}

struct FaultParams {
  std::string name;
  // A shunt fault's bus; an open conductor's: its branch's from bus (where the break is).
  std::size_t bus = 0;
  // An open conductor's branch (index into Network::branches); unused by a shunt fault.
  std::size_t branch = 0;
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
  bool open_conductor() const { return is_open_conductor(type); }
  // The three-phase fault as the phasor model sees it: Z_f in each phase to a grounded common
  // point (no zero-sequence current flows, so Z_g does not enter). Only for balanced faults.
  Shunt as_shunt() const { return {"fault " + name, bus, z_pu}; }
  std::string_view type_name() const { return kFaultTypeNames[static_cast<std::size_t>(type)]; }
  // Which phases (a, b, c) the fault touches (an open conductor: its open poles).
  std::array<bool, 3> phases() const {
    switch (type) {
      case FaultType::kOpenA:
        return {true, false, false};
      case FaultType::kOpenB:
        return {false, true, false};
      case FaultType::kOpenC:
        return {false, false, true};
      case FaultType::kOpenAb:
        return {true, true, false};
      case FaultType::kOpenBc:
        return {false, true, true};
      case FaultType::kOpenCa:
        return {true, false, true};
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
  // Whether the fault point is grounded (every shunt type but line to line; an open conductor
  // has no fault point).
  bool grounded() const {
    return type != FaultType::kAb && type != FaultType::kBc && type != FaultType::kCa &&
           !open_conductor();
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
    case FaultType::kOpenA:
    case FaultType::kOpenB:
    case FaultType::kOpenC:
      return "one-pole-open";
    case FaultType::kOpenAb:
    case FaultType::kOpenBc:
    case FaultType::kOpenCa:
      return "two-poles-open";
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
