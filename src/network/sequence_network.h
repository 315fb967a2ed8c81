// The negative- and zero-sequence networks of the phasor model and an unbalanced fault reduced
// to its positive-sequence shunt (SPEC.md §2b; docs/MODEL.md §16; Anderson, "Analysis of Faulted
// Power Systems", IEEE Press 1995, ch. 3 and 10: the sequence networks interconnected at the
// fault by its boundary conditions; Kundur, "Power System Stability and Control", §12.4 for the
// interconnections of the three fault types).
//
// While every device injects positive-sequence current only (a converter with balanced currents)
// or is passive in the other sequences (a machine behind x2, a motor at slip 2 − s), the
// negative- and zero-sequence networks are linear, passive and source-free. Seen from the fault
// bus each is its Thevenin impedance (Z2, Z0), and the fault is, in the positive-sequence
// network, a shunt of impedance (z in each faulted phase, z_g from the fault point to ground)
//   line to ground        Z_f1 = Z2 + Z0 + 3z + 3z_g
//   line to line          Z_f1 = Z2 + 2z
//   two lines to ground   Z_f1 = z + (Z2 + z) ∥ (Z0 + z + 3z_g)
// exactly: the positive-sequence solution with that shunt is the true one. The fault's sequence
// currents then follow from the positive-sequence voltage at its bus, and every bus's negative-
// and zero-sequence voltage from the transfer impedances, V2(b) = −Z2(b, f)·I2 (one column of
// Z2 = Y2⁻¹ and one of Z0 per topology).
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <utility>
#include <vector>

#include "core/complex.h"
#include "network/network.h"

namespace ibrsim {

enum class Sequence { kNegative, kZero };

// A branch's zero-sequence series impedance and total charging in the phasor model: the given
// z0_pu / b0_pu, else for a line (no tap, no phase shift, X ≥ 0) 3·z and 0.6·b (b ≥ 0; an
// inductive b keeps b), the EMT engine's defaults (docs/MODEL.md §16); a transformer (a tap, a
// shift, a clock or `transformer = true`) and a series capacitor keep z0 = z and b0 = b (their
// windings then act through zero_sequence_admittance).
struct BranchZeroSequence {
  Complex z0;
  double b0 = 0.0;
  bool defaulted = false;  // a line that took a default
};
BranchZeroSequence branch_zero_sequence_data(const Branch& br);

// A branch's block in the zero-sequence admittance matrix (the Branch convention), by its
// windings (docs/MODEL.md §16), with z0, b0 of branch_zero_sequence_data and the neutrals'
// grounding z_g (3·z_g each, the from winding's referred through the tap as 3·z_g/t²):
//   YNyn  z0 + 3z_g/t² + 3z_g through the tap's ratio, no shift (z_g = 0: today's pi section);
//   YNd   from side (z0 + 3z_g/t²) to ground (its block y_ff = 1/(t²·z0 + 3z_g)), to side open;
//   Dyn   to side z0 + 3z_g to ground, from side open;
//   Yy, Dd no path through.
// The charging j·b0/2 stays at both ends (as a pi section's, from end scaled by 1/t²).
BranchAdmittance zero_sequence_admittance(const Branch& br);
// Whether a branch joins its ends in the zero sequence (a line, a YNyn transformer).
bool passes_zero_sequence(const Branch& br);

// The admittances to ground that the devices add to a sequence network, per bus (system pu; 0:
// open). A converter injecting positive-sequence current only adds nothing.
struct DeviceSequenceShunts {
  std::vector<Complex> y2, y0;  // by bus; empty: none
};

// Column `bus` of the sequence network's impedance matrix Z = Y⁻¹: the driving-point impedance
// z[bus] and the transfer impedances z[b] = Z(b, bus) (the voltage at b per unit current injected
// at `bus`). A bus with no path to ground in that sequence (a floating island: an ungrounded
// island in the zero sequence) has an infinite Z(bus, bus): `open` is set and z is the island's
// common-mode shape instead (the null vector of its Y with z[bus] = 1; 0 elsewhere), which the
// voltages of a floating island follow.
struct SequenceColumn {
  bool open = false;
  std::vector<Complex> z;
  Complex driving_point() const;  // z[bus]; infinity when open
  std::size_t bus = 0;
};

// Builds the sequence network of `net` (its branches, shunts as grounded-wye loads, the sources'
// z2_pu / z0_pu with z_pu as the default, the devices' shunts and `extra` shunts in this
// sequence, e.g. applied three-phase faults) and returns the column of `bus`. A zero impedance
// grounds its bus in that sequence. Throws InputError (no location) when the matrix cannot be
// solved although every island has a ground path.
SequenceColumn sequence_column(const Network& net, Sequence seq, std::size_t bus,
                               const DeviceSequenceShunts& devices,
                               const std::vector<Shunt>& extra = {});

// An unbalanced fault's connection (SPEC.md §2b): line to ground, line to line or two lines to
// ground, about its symmetric phase (0, 1, 2: a, b, c: the faulted phase of a line-to-ground
// fault, the healthy one of the others), with z in each faulted phase and z_g from the fault
// point to ground (not used by line to line).
struct UnbalancedFaultShape {
  enum class Kind { kLineToGround, kLineToLine, kTwoLinesToGround };
  Kind kind = Kind::kLineToGround;
  int phase = 0;
  Complex z, z_g;
};

// An unbalanced fault in one topology: its sequence networks seen from its bus and the shunt it
// is in the positive sequence.
struct FaultSequenceEquivalent {
  std::size_t bus = 0;
  UnbalancedFaultShape shape;
  SequenceColumn neg, zero;
  // The positive-sequence shunt Z_f1 (nullopt: infinite, e.g. a line-to-ground fault on an
  // island without a zero-sequence path, which draws no current).
  std::optional<Complex> z_f1;
  Complex z2() const { return neg.driving_point(); }
  Complex z0() const { return zero.driving_point(); }
};

// The positive-sequence shunt of a fault with sequence impedances z2, z0 at its bus (either may
// be infinite: std::isinf): the formulas above; nullopt when it is infinite. For line to line
// z0 does not enter.
std::optional<Complex> positive_sequence_shunt(const UnbalancedFaultShape& f, Complex z2,
                                               Complex z0);

// `extra_neg`, `extra_zero`: other shunts applied in that topology (three-phase faults: z in the
// negative sequence, z + 3·z_g in the zero sequence).
FaultSequenceEquivalent fault_sequence_equivalent(const Network& net, std::size_t bus,
                                                  const UnbalancedFaultShape& shape,
                                                  const DeviceSequenceShunts& devices,
                                                  const std::vector<Shunt>& extra_neg = {},
                                                  const std::vector<Shunt>& extra_zero = {});

// The fault's solution from the positive-sequence voltage v1 at its bus (phase a reference):
// the sequence currents into the fault (I1 = v1/Z_f1), its phase currents (SPEC.md §2b's
// inverse transform), and the negative- and zero-sequence voltages at its bus.
struct FaultSequenceSolution {
  Complex i1, i2, i0;
  std::array<Complex, 3> i_abc{};
  Complex v2, v0;
};
//
// With negative-sequence current sources in the network (converters with a negative-sequence
// law, docs/MODEL.md §16), e2 is their open-circuit negative-sequence voltage at the fault's bus
// in the network without the fault (e2 = Σ_k Z2(f, k)·I2_k): the negative-sequence network at
// the fault is e2 behind Z2, and the fault draws I1 = (v1 − c·Z_f1·e2)/Z_f1 with
// c = fault_source_coupling(eq).
FaultSequenceSolution solve_fault_sequences(const FaultSequenceEquivalent& eq, Complex v1,
                                            Complex e2 = 0.0);
// The positive-sequence current c·e2 that the sources' e2 injects at the fault's bus besides the
// shunt Z_f1 (which draws v1/Z_f1): c = κ·r²/Z_f1 with r = a^k for the symmetric phase k and
// κ = −1 (line to ground), +1 (line to line), Zc/(Zb + Zc) (two lines to ground, Zb = Z2 + z,
// Zc = Z0 + z + 3z_g). 0 when the fault draws no current (Z_f1 infinite).
Complex fault_source_coupling(const FaultSequenceEquivalent& eq);
// The negative- and zero-sequence voltages at bus b (the faulted network's: −Z(b, f)·I, or the
// common mode of a floating island).
Complex negative_sequence_voltage(const FaultSequenceEquivalent& eq,
                                  const FaultSequenceSolution& sol, std::size_t b);
Complex zero_sequence_voltage(const FaultSequenceEquivalent& eq, const FaultSequenceSolution& sol,
                              std::size_t b);

// An open conductor (docs/MODEL.md §16 "Open conductors"; Anderson, "Analysis of Faulted Power
// Systems", ch. 4): one or two poles of a branch open at its from end F. The break lies between
// F and an internal node F' that takes the branch's from end. Seen across the break (F to F',
// the break open) the negative- and zero-sequence networks are their Thevenin impedances Z2',
// Z0' (the branch in place, the devices' shunts), and the positive-sequence network sees, in
// series between F and F', the impedance
//   one pole open         Z_s1 = Z2' ∥ Z0'      (I1 + I2 + I0 = 0, v1 = v2 = v0)
//   two poles open        Z_s1 = Z2' + Z0'      (I1 = I2 = I0, v1 + v2 + v0 = 0)
// about the symmetric phase (the open pole, or the closed one of two); I through the break from
// F to F', v = V(F) − V(F') across it.
struct OpenConductorShape {
  bool two_poles = false;
  int phase = 0;  // 0, 1, 2: a, b, c
};
// The network with branch `branch`'s from end moved to a new bus F' (appended, named after the
// branch) and, when `z_series` is given, a branch of that impedance from F to F' (appended): the
// positive-sequence network of an open conductor (nullopt: infinite, the break open). Bus and
// branch indices of `net` keep their meaning.
Network with_break(const Network& net, std::size_t branch, std::optional<Complex> z_series);
// Z_s1 of the formulas above (z2, z0 may be infinite); nullopt when it is infinite.
std::optional<Complex> open_conductor_series_impedance(const OpenConductorShape& shape, Complex z2,
                                                       Complex z0);
struct BreakSequenceEquivalent {
  std::size_t from = 0, internal = 0;  // F and F' (with_break's bus)
  OpenConductorShape shape;
  // Per unit current injected at F' and drawn at F: every bus's voltage (z[F'] − z[F] = Z');
  // `open` (the break separates an island without a path to ground in that sequence: Z'
  // infinite): z is the voltage per unit break voltage v (−1 on F''s floating side, +1 on F's).
  SequenceColumn neg, zero;
  std::optional<Complex> z_s1;  // nullopt: infinite (no positive-sequence current)
  Complex z2() const;
  Complex z0() const;
};
// `broken`: the topology's network with the break open (with_break(·, branch, nullopt), the
// tripped branches out); `extra_*` as for fault_sequence_equivalent.
BreakSequenceEquivalent break_sequence_equivalent(const Network& broken, std::size_t from,
                                                  std::size_t internal,
                                                  const OpenConductorShape& shape,
                                                  const DeviceSequenceShunts& devices,
                                                  const std::vector<Shunt>& extra_neg = {},
                                                  const std::vector<Shunt>& extra_zero = {});
// The positive-sequence current through the break (F to F') and the voltage across it, from the
// bus voltages at the branch's ends in the faulted network: `br` is the branch (F' to its to
// bus), Z_s1 in series at its from end (nullopt: open).
struct BreakPositiveSequence {
  Complex i1, v1;
};
// `j_internal`: a current injected at F' besides (the negative-sequence sources' −c·e2', below).
BreakPositiveSequence break_positive_sequence(const Branch& br, std::optional<Complex> z_s1,
                                              Complex v_from, Complex v_to,
                                              Complex j_internal = 0.0);
// The break's sequence currents (F to F'), voltages across it (V(F) − V(F')) and phase currents.
// With negative-sequence current sources (docs/MODEL.md §16, "Open conductors with negative-
// sequence sources"), e2 is their open-circuit negative-sequence voltage across the break
// (V(F) − V(F') with the break open, e2' = Σ_k (Z2(F, k) − Z2(F', k))·I2_k): the negative
// network across the break is e2 behind Z2' (v2 = e2 − Z2'·I2).
struct BreakSequenceSolution {
  Complex i1, i2, i0, v1, v2, v0;
  Complex e2;
  std::array<Complex, 3> i_abc{};
};
BreakSequenceSolution solve_break_sequences(const BreakSequenceEquivalent& eq,
                                            const BreakPositiveSequence& p, Complex e2 = 0.0);
// The break with the sources' e2 is, in the positive-sequence network, Z_s1 in parallel with a
// current −c·e2 from F to F' (I1 = v1/Z_s1 − c·e2):
//   one pole open    c = r²/Z2'     (0 when Z2' is infinite)
//   two poles open   c = −r²/Z_s1
// with r = a^k for the symmetric phase k; 0 when the break carries no current (Z_s1 infinite).
Complex open_conductor_source_coupling(const BreakSequenceEquivalent& eq);
// That current source with F' eliminated (F' joins only Z_s1 and the branch `br`): the
// positive-sequence currents injected at F and at the branch's to bus T per unit e2,
//   g_F = c·y_ff·Z_s1/(1 + y_ff·Z_s1),  g_T = c·y_tf·Z_s1/(1 + y_ff·Z_s1)
// (y_ff, y_tf the branch's admittances, F' its from end); {0, 0} when c = 0.
std::pair<Complex, Complex> open_conductor_injection_pair(const Branch& br,
                                                          const BreakSequenceEquivalent& eq);
// The negative- and zero-sequence voltages at bus b with the break's currents.
Complex negative_sequence_voltage(const BreakSequenceEquivalent& eq,
                                  const BreakSequenceSolution& sol, std::size_t b);
Complex zero_sequence_voltage(const BreakSequenceEquivalent& eq, const BreakSequenceSolution& sol,
                              std::size_t b);

// The phase a b c of the symmetrical components (x0, x1, x2), SPEC.md §2b:
// X_a = X0 + X1 + X2, X_b = X0 + a²X1 + aX2, X_c = X0 + aX1 + a²X2, a = e^{j2π/3}.
std::array<Complex, 3> phases_of_sequences(Complex x0, Complex x1, Complex x2);

}  // namespace ibrsim
