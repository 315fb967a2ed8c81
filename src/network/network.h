// The network: buses, series branches (pi sections), shunt impedances, and sources behind
// impedance (SPEC.md §2). Plain data, filled by the scenario reader; the admittance matrix and
// the Thevenin / Kron equivalents are computed from it for any topology.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>

#include "core/complex.h"
#include "network/windings.h"

namespace ibrsim {

struct Bus {
  std::string name;
};

// Series impedance z_pu between two buses with total line charging b_pu split at both ends, and
// an ideal transformer τ:1 at the from end, τ = tap_ratio·e^{j·shift_deg} (MATPOWER's branch
// model, the same as the power flow's): the pi section sits on the transformer's secondary, so
// with y_s = 1/z_pu and y_c = j·b_pu/2
//   I_from = (y_s + y_c)/t²·V_from − y_s/conj(τ)·V_to,   I_to = −y_s/τ·V_from + (y_s + y_c)·V_to
// (currents injected into the branch). A phase shift makes the admittance matrix non-symmetric.
struct Branch {
  std::string name;
  std::size_t from = 0;
  std::size_t to = 0;
  Complex z_pu;
  double b_pu = 0.0;
  double tap_ratio = 1.0;  // off-nominal ratio t at the from end, > 0
  double shift_deg = 0.0;  // phase shift θ of the from-end tap (V_from leads the secondary by θ)
  // Zero-sequence data (SPEC.md §2b), when given: the series z0 and the total charging b0. The
  // EMT engine's defaults for a line are 3·z and 0.6·b (docs/MODEL.md §16).
  std::optional<Complex> z0_pu{};
  std::optional<double> b0_pu{};
  // A transformer's windings (docs/MODEL.md §16): `transformer` marks a branch at nominal ratio
  // without shift as one (a tap or a shift makes any branch one); the connection's clock adds
  // clock·30° to the positive sequence's from-end shift (the negative sequence takes the
  // opposite), its windings set the zero-sequence path, and z_ground_pu grounds the neutral of
  // each grounded wye (N, n) winding. The default YNyn0 with z_ground_pu = 0 is the model above.
  bool transformer = false;
  WindingConnection windings{};
  Complex z_ground_pu{0.0, 0.0};
};

// The four entries of a branch's admittance block (see Branch).
struct BranchAdmittance {
  Complex ff, ft, tf, tt;
};
BranchAdmittance branch_admittance(const Branch& br);

// Whether a branch has an off-nominal tap or a phase shift (anything but a plain pi section).
inline bool has_tap(const Branch& br) {
  return br.tap_ratio != 1.0 || br.shift_deg != 0.0 || br.windings.clock != 0;
}
// Whether a branch is a transformer (a tap, a shift, or `transformer = true`): only these take
// a winding connection.
inline bool is_transformer(const Branch& br) {
  return has_tap(br) || br.transformer;
}
// Whether a branch's windings differ from the default YNyn0 solidly grounded (the pi section
// with z0 = z of a transformer).
inline bool has_windings(const Branch& br) {
  return br.windings != WindingConnection{} || br.z_ground_pu != Complex(0.0);
}
// The positive-sequence phase shift of the from-end tap: shift_deg and the windings' clock.
inline double positive_sequence_shift_deg(const Branch& br) {
  return br.shift_deg + clock_shift_deg(br.windings);
}

// How a three-phase load's impedances are connected (docs/MODEL.md §16): a grounded wye (z from
// each phase to ground), a wye with a floating star point, or a delta (3·z between each pair of
// phases, the same in the positive and negative sequences). The last two are open in the zero
// sequence.
enum class LoadConnection { kWyeGrounded, kWye, kDelta };

// A constant shunt impedance to ground (impedance load, fault, capacitor bank): z_pu is the
// per-phase (wye-equivalent) impedance whatever the connection.
struct Shunt {
  std::string name;
  std::size_t bus = 0;
  Complex z_pu;
  LoadConnection connection = LoadConnection::kWyeGrounded;
};

// An ideal voltage u_pu behind z_pu. z_pu == 0 makes the bus voltage fixed (an infinite bus).
struct Source {
  std::string name;
  std::size_t bus = 0;
  Complex u_pu;
  Complex z_pu;
  // Zero- and negative-sequence impedances, when given (default: z_pu).
  std::optional<Complex> z0_pu{}, z2_pu{};
};

// Impedances with a magnitude below this are treated as zero (bolted faults, ideal sources).
inline constexpr double kZeroImpedancePu = 1e-12;

struct Network {
  std::vector<Bus> buses;
  std::vector<Branch> branches;
  std::vector<Shunt> shunts;
  std::vector<Source> sources;

  std::optional<std::size_t> find_bus(const std::string& name) const;
  // Adds the bus if it is not there yet; returns its index.
  std::size_t add_bus(const std::string& name);
  std::vector<std::string> bus_names() const;
};

// The network with the listed branches removed (e.g. tripped by protection).
Network without_branches(const Network& net, const std::vector<std::size_t>& open);

// Groups of buses connected by branches. One group = a connected network.
std::vector<std::vector<std::size_t>> islands(const Network& net);

// The bus admittance matrix: branches (pi model), shunts, `extra` shunts (e.g. an applied
// fault) and the Norton admittance 1/z of every non-ideal source. Shunts with zero impedance
// are not representable here; see reduce_to_ports.
Eigen::SparseMatrix<Complex> admittance_matrix(const Network& net,
                                               const std::vector<Shunt>& extra = {});

}  // namespace ibrsim
