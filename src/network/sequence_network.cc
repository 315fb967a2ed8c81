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

namespace {

constexpr std::size_t kNone = static_cast<std::size_t>(-1);

// The column of a unit current injected at `plus` and, when `minus` is not kNone, drawn at
// `minus` (a series break's Thevenin view), with the island rules of SequenceColumn. Across a
// break (`minus` given) in two islands of which one floats, the impedance is infinite: `open`,
// and z is −1 on the floating island of `plus`, +1 on the floating island of `minus` (the
// voltages per unit break voltage, the other side carrying no current).
SequenceColumn solve_column(const Network& net, Sequence seq, std::size_t plus, std::size_t minus,
                            const DeviceSequenceShunts& devices, const std::vector<Shunt>& extra) {
  const std::size_t n = net.buses.size();
  const SequenceMatrix m = assemble(net, seq, devices, extra);
  SequenceColumn col;
  col.bus = plus;
  col.z.assign(n, 0.0);
  if (minus == kNone && m.grounded[plus]) return col;  // Z(·, bus) = 0: the bus is held at zero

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
  // itself, to 1: the solution is then the island's null vector, its common mode. Across a
  // break within one floating island the injections cancel: it is pinned to 0 at `minus`.
  std::vector<bool> anchor(n, false);
  std::vector<bool> anchored(n, false);
  const std::size_t own = find(plus);
  if (minus != kNone && find(minus) != own &&
      (!island_grounded[own] || !island_grounded[find(minus)])) {
    col.open = true;
    const std::size_t other = find(minus);
    for (std::size_t i = 0; i < n; ++i) {
      if (find(i) == own && !island_grounded[own]) col.z[i] = -1.0;
      if (find(i) == other && !island_grounded[other] && island_grounded[own]) col.z[i] = 1.0;
    }
    return col;
  }
  if (minus != kNone && find(minus) == own && !island_grounded[own]) {
    anchor[minus] = true;
    anchored[own] = true;
  }
  col.open = minus == kNone && !island_grounded[own];
  if (col.open) {
    anchor[plus] = true;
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
  if (free_index[plus] >= 0) rhs(free_index[plus]) = 1.0;
  if (minus != kNone && free_index[minus] >= 0 && !anchor[minus]) rhs(free_index[minus]) = -1.0;
  const auto singular = [&] {
    return InputError({}, "",
                      fmt::format("the {}-sequence network seen from bus '{}' cannot be solved",
                                  seq == Sequence::kNegative ? "negative" : "zero",
                                  net.buses[minus == kNone ? plus : minus].name));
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

}  // namespace

SequenceColumn sequence_column(const Network& net, Sequence seq, std::size_t bus,
                               const DeviceSequenceShunts& devices,
                               const std::vector<Shunt>& extra) {
  return solve_column(net, seq, bus, kNone, devices, extra);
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

Network with_break(const Network& net, std::size_t branch, std::optional<Complex> z_series) {
  Network out = net;
  const std::size_t from = net.branches[branch].from, internal = net.buses.size();
  out.buses.push_back({net.branches[branch].name + "'"});
  out.branches[branch].from = internal;
  if (z_series) {
    Branch s;
    s.name = "break of " + net.branches[branch].name;
    s.from = from;
    s.to = internal;
    s.z_pu = *z_series;
    out.branches.push_back(s);
  }
  return out;
}

std::optional<Complex> open_conductor_series_impedance(const OpenConductorShape& shape, Complex z2,
                                                       Complex z0) {
  const bool i2 = is_infinite(z2), i0 = is_infinite(z0);
  if (shape.two_poles) {
    if (i2 || i0) return std::nullopt;
    return z2 + z0;
  }
  if (i2 && i0) return std::nullopt;
  if (i2) return z0;
  if (i0) return z2;
  if (std::abs(z2 + z0) == 0.0) return std::nullopt;  // a resonance: no current
  return z2 * z0 / (z2 + z0);
}

Complex BreakSequenceEquivalent::z2() const {
  return neg.open ? infinite() : neg.z[internal] - neg.z[from];
}
Complex BreakSequenceEquivalent::z0() const {
  return zero.open ? infinite() : zero.z[internal] - zero.z[from];
}

BreakSequenceEquivalent break_sequence_equivalent(const Network& broken, std::size_t from,
                                                  std::size_t internal,
                                                  const OpenConductorShape& shape,
                                                  const DeviceSequenceShunts& devices,
                                                  const std::vector<Shunt>& extra_neg,
                                                  const std::vector<Shunt>& extra_zero) {
  BreakSequenceEquivalent eq;
  eq.from = from;
  eq.internal = internal;
  eq.shape = shape;
  eq.neg = solve_column(broken, Sequence::kNegative, internal, from, devices, extra_neg);
  eq.zero = solve_column(broken, Sequence::kZero, internal, from, devices, extra_zero);
  eq.z_s1 = open_conductor_series_impedance(shape, eq.z2(), eq.z0());
  return eq;
}

BreakPositiveSequence break_positive_sequence(const Branch& br, std::optional<Complex> z_s1,
                                              Complex v_from, Complex v_to, Complex j_internal) {
  const BranchAdmittance y = branch_admittance(br);
  BreakPositiveSequence p;
  if (!z_s1) {
    // No current through the break: F' floats on the branch, y_ff·V(F') + y_ft·V(T) = 0.
    p.i1 = 0.0;
    p.v1 = v_from + y.ft * v_to / y.ff;
    return p;
  }
  if (std::abs(*z_s1) <= kZeroImpedancePu) {
    p.i1 = y.ff * v_from + y.ft * v_to - j_internal;
    p.v1 = *z_s1 * (p.i1 + j_internal);
    return p;
  }
  // F' between Z_s1 and the branch: (y_s + y_ff)·V(F') = y_s·V(F) − y_ft·V(T) + J, and the
  // break carries into F' what the branch takes less J.
  const Complex ys = 1.0 / *z_s1;
  const Complex v_internal = (ys * v_from - y.ft * v_to + j_internal) / (ys + y.ff);
  p.v1 = v_from - v_internal;
  p.i1 = ys * p.v1 + j_internal;
  return p;
}

Complex open_conductor_source_coupling(const BreakSequenceEquivalent& eq) {
  if (!eq.z_s1) return 0.0;
  const Complex r = std::pow(kA, eq.shape.phase);
  if (eq.shape.two_poles) return -r * r / *eq.z_s1;
  if (is_infinite(eq.z2())) return 0.0;
  return r * r / eq.z2();
}

std::pair<Complex, Complex> open_conductor_injection_pair(const Branch& br,
                                                          const BreakSequenceEquivalent& eq) {
  const Complex c = open_conductor_source_coupling(eq);
  if (c == Complex(0.0)) return {0.0, 0.0};
  const BranchAdmittance y = branch_admittance(br);
  const Complex share = c * *eq.z_s1 / (1.0 + y.ff * *eq.z_s1);
  return {share * y.ff, share * y.tf};
}

BreakSequenceSolution solve_break_sequences(const BreakSequenceEquivalent& eq,
                                            const BreakPositiveSequence& p, Complex e2) {
  // Referred to the symmetric phase k as in solve_fault_sequences.
  const Complex r = std::pow(kA, eq.shape.phase);
  const Complex i1r = std::conj(r) * p.i1, v1r = std::conj(r) * p.v1, e2r = r * e2;
  const Complex z2 = eq.z2(), z0 = eq.z0();
  const bool inf2 = is_infinite(z2), inf0 = is_infinite(z0);
  Complex i2r = 0.0, i0r = 0.0, v2r = 0.0, v0r = 0.0;
  if (!eq.shape.two_poles) {
    // The open pole carries nothing, the closed ones no voltage: v1 = v2 = v0, ΣI = 0.
    v2r = v0r = v1r;
    i2r = inf2 ? Complex(0.0) : (e2r - v1r) / z2;
    i0r = inf0 ? Complex(0.0) : -v1r / z0;
  } else {
    // The open poles carry nothing, the closed one no voltage: I1 = I2 = I0, Σv = 0.
    i2r = i0r = i1r;
    if (!inf2) {
      v2r = e2r - z2 * i2r;
      v0r = -v1r - v2r;
    } else if (!inf0) {
      v0r = -z0 * i0r;
      v2r = -v1r - v0r;
    } else {
      v0r = -v1r;
    }
  }
  BreakSequenceSolution s;
  s.i1 = p.i1;
  s.v1 = p.v1;
  s.i2 = std::conj(r) * i2r;
  s.v2 = std::conj(r) * v2r;
  s.i0 = i0r;
  s.v0 = v0r;
  s.e2 = e2;
  s.i_abc = phases_of_sequences(s.i0, s.i1, s.i2);
  return s;
}

Complex negative_sequence_voltage(const BreakSequenceEquivalent& eq,
                                  const BreakSequenceSolution& sol, std::size_t b) {
  return eq.neg.open ? eq.neg.z[b] * (sol.v2 - sol.e2) : eq.neg.z[b] * sol.i2;
}

Complex zero_sequence_voltage(const BreakSequenceEquivalent& eq, const BreakSequenceSolution& sol,
                              std::size_t b) {
  return eq.zero.open ? eq.zero.z[b] * sol.v0 : eq.zero.z[b] * sol.i0;
}

}  // namespace ibrsim
