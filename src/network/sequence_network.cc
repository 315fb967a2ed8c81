#include "network/sequence_network.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <Eigen/SparseLU>

#include "core/error.h"

namespace ibrsim {

namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);  // a = e^{j2π/3} (SPEC.md §2b)

bool is_infinite(Complex z) {
  return std::isinf(z.real()) || std::isinf(z.imag());
}
Complex infinite() {
  return {std::numeric_limits<double>::infinity(), 0.0};
}

// The sequence network's admittance matrix, the buses it grounds (a zero impedance to ground)
// and the buses with an element to ground (a shunt, a source, a device, a branch's charging).
struct SequenceMatrix {
  Eigen::SparseMatrix<Complex> y;
  std::vector<bool> grounded, to_ground;
};

SequenceMatrix assemble(const Network& net, Sequence seq, const DeviceSequenceShunts& devices,
                        const std::vector<Shunt>& extra) {
  const std::size_t n = net.buses.size();
  SequenceMatrix m;
  m.grounded.assign(n, false);
  m.to_ground.assign(n, false);
  std::vector<Eigen::Triplet<Complex>> t;
  t.reserve(4 * net.branches.size() + net.shunts.size() + net.sources.size() + n);
  for (const Branch& br : net.branches) {
    BranchAdmittance y;
    if (seq == Sequence::kNegative) {
      // A phase shifter and the windings' clock turn the negative sequence the other way
      // (emt_network.cc's ratio).
      Branch b = br;
      b.shift_deg = -positive_sequence_shift_deg(br);
      b.windings.clock = 0;
      y = branch_admittance(b);
    } else {
      y = zero_sequence_admittance(br);
    }
    const auto f = static_cast<Eigen::Index>(br.from), k = static_cast<Eigen::Index>(br.to);
    t.emplace_back(f, f, y.ff);
    t.emplace_back(f, k, y.ft);
    t.emplace_back(k, f, y.tf);
    t.emplace_back(k, k, y.tt);
    // Its elements to ground: the charging, and in the zero sequence a grounded wye facing a
    // delta.
    const double b = seq == Sequence::kNegative ? br.b_pu : branch_zero_sequence_data(br).b0;
    const WindingConnection& w = br.windings;
    const bool zero = seq == Sequence::kZero;
    if (b != 0.0 || (zero && w.from == Winding::kGroundedWye && w.to == Winding::kDelta))
      m.to_ground[br.from] = true;
    if (b != 0.0 || (zero && w.from == Winding::kDelta && w.to == Winding::kGroundedWye))
      m.to_ground[br.to] = true;
  }
  auto shunt = [&](std::size_t bus, Complex z) {
    if (std::abs(z) <= kZeroImpedancePu) {
      m.grounded[bus] = true;
      return;
    }
    const auto i = static_cast<Eigen::Index>(bus);
    t.emplace_back(i, i, 1.0 / z);
    m.to_ground[bus] = true;
  };
  // Loads and fixed shunts: the same impedance in the negative sequence (a delta of 3·z is a
  // wye of z there); in the zero sequence a grounded wye's, open for a wye or a delta.
  for (const Shunt& sh : net.shunts)
    if (seq == Sequence::kNegative || sh.connection == LoadConnection::kWyeGrounded)
      shunt(sh.bus, sh.z_pu);
  for (const Shunt& sh : extra) shunt(sh.bus, sh.z_pu);
  for (const Source& src : net.sources)
    shunt(src.bus,
          seq == Sequence::kNegative ? src.z2_pu.value_or(src.z_pu) : src.z0_pu.value_or(src.z_pu));
  const std::vector<Complex>& dy = seq == Sequence::kNegative ? devices.y2 : devices.y0;
  for (std::size_t b = 0; b < dy.size() && b < n; ++b)
    if (dy[b] != Complex(0.0)) {
      const auto i = static_cast<Eigen::Index>(b);
      t.emplace_back(i, i, dy[b]);
      m.to_ground[b] = true;
    }
  const auto nn = static_cast<Eigen::Index>(n);
  m.y.resize(nn, nn);
  m.y.setFromTriplets(t.begin(), t.end());
  m.y.makeCompressed();
  return m;
}

}  // namespace

BranchZeroSequence branch_zero_sequence_data(const Branch& br) {
  const bool line = !is_transformer(br) && br.z_pu.imag() >= 0.0;
  BranchZeroSequence zs;
  zs.z0 = br.z0_pu.value_or(line ? 3.0 * br.z_pu : br.z_pu);
  zs.b0 = br.b0_pu.value_or(line && br.b_pu >= 0.0 ? 0.6 * br.b_pu : br.b_pu);
  zs.defaulted = line && (!br.z0_pu || !br.b0_pu);
  return zs;
}

bool passes_zero_sequence(const Branch& br) {
  return br.windings.from == Winding::kGroundedWye && br.windings.to == Winding::kGroundedWye;
}

BranchAdmittance zero_sequence_admittance(const Branch& br) {
  const BranchZeroSequence zs = branch_zero_sequence_data(br);
  const double t = br.tap_ratio, t2 = t * t;
  const Complex yc(0.0, zs.b0 / 2.0);  // the charging, at both ends as in every sequence
  const Winding wf = br.windings.from, wt = br.windings.to;
  // The neutrals' 3·z_g referred to the secondary (the pi section's side): 3·z_g/t² for the
  // from winding's, 3·z_g for the to winding's.
  const Complex zg_from = 3.0 * br.z_ground_pu / t2, zg_to = 3.0 * br.z_ground_pu;
  BranchAdmittance y{yc / t2, 0.0, 0.0, yc};
  if (wf == Winding::kGroundedWye && wt == Winding::kGroundedWye) {
    // YNyn: through, the tap's ratio and no shift.
    const Complex ys = 1.0 / (zs.z0 + zg_from + zg_to);
    return {(ys + yc) / t2, -ys / t, -ys / t, ys + yc};
  }
  if (wf == Winding::kGroundedWye && wt == Winding::kDelta)
    y.ff += 1.0 / (zs.z0 + zg_from) / t2;  // YNd: the delta shorts the zero sequence
  else if (wf == Winding::kDelta && wt == Winding::kGroundedWye)
    y.tt += 1.0 / (zs.z0 + zg_to);  // Dyn
  // Yy, Dd (and any ungrounded wye): no zero-sequence path through.
  return y;
}

Complex SequenceColumn::driving_point() const {
  return open ? infinite() : z[bus];
}

SequenceColumn sequence_column(const Network& net, Sequence seq, std::size_t bus,
                               const DeviceSequenceShunts& devices,
                               const std::vector<Shunt>& extra) {
  const std::size_t n = net.buses.size();
  const SequenceMatrix m = assemble(net, seq, devices, extra);
  SequenceColumn col;
  col.bus = bus;
  col.z.assign(n, 0.0);
  if (m.grounded[bus]) return col;  // Z(·, bus) = 0: the bus is held at zero in this sequence

  // Islands (connected by branches): one with no element to ground floats in this sequence.
  std::vector<std::size_t> parent(n);
  for (std::size_t i = 0; i < n; ++i) parent[i] = i;
  auto find = [&](std::size_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  // (In the zero sequence only the branches that pass it join their ends: a YNd, Dyn, Yy or Dd
  // transformer separates them.)
  for (const Branch& br : net.branches)
    if (seq == Sequence::kNegative || passes_zero_sequence(br)) parent[find(br.from)] = find(br.to);
  std::vector<bool> island_grounded(n, false);
  for (std::size_t i = 0; i < n; ++i)
    if (m.grounded[i] || m.to_ground[i]) island_grounded[find(i)] = true;
  // Each floating island's voltage is pinned at one bus (its anchor): to 0 for the islands that
  // do not hold `bus` (no current reaches them), and for the island that holds it, at `bus`
  // itself, to 1: the solution is then the island's null vector, its common mode.
  std::vector<bool> anchor(n, false);
  std::vector<bool> anchored(n, false);
  const std::size_t own = find(bus);
  col.open = !island_grounded[own];
  if (col.open) {
    anchor[bus] = true;
    anchored[own] = true;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t r = find(i);
    if (!island_grounded[r] && !anchored[r]) {
      anchor[i] = true;
      anchored[r] = true;
    }
  }

  std::vector<Eigen::Index> free_index(n, -1);
  Eigen::Index nf = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (!m.grounded[i]) free_index[i] = nf++;
  std::vector<Eigen::Triplet<Complex>> t;
  t.reserve(static_cast<std::size_t>(m.y.nonZeros()) + n);
  for (Eigen::Index c = 0; c < m.y.outerSize(); ++c) {
    const Eigen::Index fc = free_index[static_cast<std::size_t>(c)];
    if (fc < 0) continue;  // a grounded bus's voltage is 0: its column drops out
    for (Eigen::SparseMatrix<Complex>::InnerIterator e(m.y, c); e; ++e) {
      const auto r = static_cast<std::size_t>(e.row());
      if (free_index[r] < 0 || anchor[r]) continue;
      t.emplace_back(free_index[r], fc, e.value());
    }
  }
  for (std::size_t i = 0; i < n; ++i)
    if (anchor[i]) t.emplace_back(free_index[i], free_index[i], 1.0);
  Eigen::SparseMatrix<Complex> a(nf, nf);
  a.setFromTriplets(t.begin(), t.end());
  a.makeCompressed();
  Eigen::VectorXcd rhs = Eigen::VectorXcd::Zero(nf);
  rhs(free_index[bus]) = 1.0;
  const auto singular = [&] {
    return InputError(
        {}, "",
        fmt::format("the {}-sequence network seen from bus '{}' cannot be solved",
                    seq == Sequence::kNegative ? "negative" : "zero", net.buses[bus].name));
  };
  Eigen::SparseLU<Eigen::SparseMatrix<Complex>, Eigen::COLAMDOrdering<int>> lu;
  lu.compute(a);
  if (lu.info() != Eigen::Success) throw singular();
  const Eigen::VectorXcd x = lu.solve(rhs);
  // A pivot zero only to rounding passes the factorisation: the solution then does not solve
  // the equations, or is not finite.
  if (!x.allFinite() ||
      (a * x - rhs).cwiseAbs().maxCoeff() > 1e-8 * std::max(1.0, x.cwiseAbs().maxCoeff()))
    throw singular();
  for (std::size_t i = 0; i < n; ++i)
    if (free_index[i] >= 0) col.z[i] = x(free_index[i]);
  return col;
}

std::optional<Complex> positive_sequence_shunt(const UnbalancedFaultShape& f, Complex z2,
                                               Complex z0) {
  using Kind = UnbalancedFaultShape::Kind;
  switch (f.kind) {
    case Kind::kLineToGround:
      if (is_infinite(z2) || is_infinite(z0)) return std::nullopt;
      return z2 + z0 + 3.0 * f.z + 3.0 * f.z_g;
    case Kind::kLineToLine:
      if (is_infinite(z2)) return std::nullopt;
      return z2 + 2.0 * f.z;
    case Kind::kTwoLinesToGround: {
      const Complex a = z2 + f.z, b = z0 + f.z + 3.0 * f.z_g;
      const bool ia = is_infinite(z2), ib = is_infinite(z0);
      if (ia && ib) return std::nullopt;
      if (ia) return f.z + b;
      if (ib) return f.z + a;
      if (std::abs(a + b) == 0.0) return std::nullopt;  // a resonance: no current
      return f.z + a * b / (a + b);
    }
  }
  return std::nullopt;
}

FaultSequenceEquivalent fault_sequence_equivalent(const Network& net, std::size_t bus,
                                                  const UnbalancedFaultShape& shape,
                                                  const DeviceSequenceShunts& devices,
                                                  const std::vector<Shunt>& extra_neg,
                                                  const std::vector<Shunt>& extra_zero) {
  FaultSequenceEquivalent eq;
  eq.bus = bus;
  eq.shape = shape;
  eq.neg = sequence_column(net, Sequence::kNegative, bus, devices, extra_neg);
  // A line-to-line fault has no zero-sequence connection: its column is not needed.
  if (shape.kind != UnbalancedFaultShape::Kind::kLineToLine)
    eq.zero = sequence_column(net, Sequence::kZero, bus, devices, extra_zero);
  else
    eq.zero.z.assign(net.buses.size(), 0.0), eq.zero.bus = bus;
  eq.z_f1 = positive_sequence_shunt(shape, eq.z2(), eq.z0());
  return eq;
}

std::array<Complex, 3> phases_of_sequences(Complex x0, Complex x1, Complex x2) {
  const Complex a2 = kA * kA;
  return {x0 + x1 + x2, x0 + a2 * x1 + kA * x2, x0 + kA * x1 + a2 * x2};
}

namespace {
// The share κ of the sources' negative-sequence open-circuit voltage e2 (referred to the
// symmetric phase) in the positive-sequence equation of the fault, I1' = (V1' − κ·e2')/Z_f1:
// line to ground −1, line to line +1, two lines to ground Zc/(Zb + Zc) with Zb = Z2 + z,
// Zc = Z0 + z + 3z_g (docs/MODEL.md §16, "Negative-sequence sources").
Complex source_share(const FaultSequenceEquivalent& eq) {
  using Kind = UnbalancedFaultShape::Kind;
  const UnbalancedFaultShape& f = eq.shape;
  switch (f.kind) {
    case Kind::kLineToGround:
      return -1.0;
    case Kind::kLineToLine:
      return 1.0;
    case Kind::kTwoLinesToGround: {
      if (is_infinite(eq.z2())) return 0.0;
      if (is_infinite(eq.z0())) return 1.0;
      const Complex zb = eq.z2() + f.z, zc = eq.z0() + f.z + 3.0 * f.z_g;
      return zc / (zb + zc);
    }
  }
  return 0.0;
}
}  // namespace

Complex fault_source_coupling(const FaultSequenceEquivalent& eq) {
  if (!eq.z_f1) return 0.0;
  const Complex r = std::pow(kA, eq.shape.phase);
  return source_share(eq) * r * r / *eq.z_f1;
}

FaultSequenceSolution solve_fault_sequences(const FaultSequenceEquivalent& eq, Complex v1,
                                            Complex e2) {
  using Kind = UnbalancedFaultShape::Kind;
  const UnbalancedFaultShape& f = eq.shape;
  // The components referred to the fault's symmetric phase k: X1' = a^{-k}·X1, X2' = a^{k}·X2,
  // X0' = X0 (phase k takes the role of a).
  const Complex r = std::pow(kA, f.phase);
  const Complex v1r = std::conj(r) * v1, e2r = r * e2;
  const Complex i1r = eq.z_f1 ? (v1r - source_share(eq) * e2r) / *eq.z_f1 : Complex(0.0);
  const Complex z2 = eq.z2(), z0 = eq.z0();
  Complex i2r = 0.0, i0r = 0.0, v2r = 0.0, v0r = 0.0;
  switch (f.kind) {
    case Kind::kLineToGround:
      // I1 = I2 = I0; V0 + V1 + V2 = 3(z + z_g)·I0 at the faulted phase; V2 = e2 − Z2·I2.
      i2r = i0r = i1r;
      v2r = is_infinite(z2) ? Complex(0.0) : e2r - z2 * i2r;
      v0r = 3.0 * (f.z + f.z_g) * i0r - v1r - v2r;
      break;
    case Kind::kLineToLine:
      // I2 = −I1, I0 = 0; V1 − V2 = 2z·I1.
      i2r = -i1r;
      v2r = v1r - 2.0 * f.z * i1r;
      break;
    case Kind::kTwoLinesToGround: {
      // V1 − z·I1 = V2 − z·I2 = V0 − (z + 3z_g)·I0 = v_x; I1 + I2 + I0 = 0; V2 = e2 − Z2·I2.
      const Complex vx = v1r - f.z * i1r;
      i2r = is_infinite(z2) ? Complex(0.0) : (e2r - vx) / (z2 + f.z);
      i0r = is_infinite(z0) ? Complex(0.0) : -vx / (z0 + f.z + 3.0 * f.z_g);
      v2r = vx + f.z * i2r;
      v0r = vx + (f.z + 3.0 * f.z_g) * i0r;
      break;
    }
  }
  FaultSequenceSolution s;
  s.i1 = r * i1r;
  s.i2 = std::conj(r) * i2r;
  s.i0 = i0r;
  s.v2 = std::conj(r) * v2r;
  s.v0 = v0r;
  s.i_abc = phases_of_sequences(s.i0, s.i1, s.i2);
  return s;
}

Complex negative_sequence_voltage(const FaultSequenceEquivalent& eq,
                                  const FaultSequenceSolution& sol, std::size_t b) {
  return eq.neg.open ? sol.v2 * eq.neg.z[b] : -eq.neg.z[b] * sol.i2;
}

Complex zero_sequence_voltage(const FaultSequenceEquivalent& eq, const FaultSequenceSolution& sol,
                              std::size_t b) {
  return eq.zero.open ? sol.v0 * eq.zero.z[b] : -eq.zero.z[b] * sol.i0;
}

}  // namespace ibrsim
