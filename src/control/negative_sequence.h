// The converter's negative-sequence current law under unbalance and the phase-current limit
// (SPEC.md §2b), written once and used by every engine. Currents are on the converter's own
// base, voltages in pu; phasors are rms-magnitude, phase-a reference, generator convention
// (injected into the network). Fortescue amplitude-invariant, a = e^{j2π/3}.
#pragma once

#include <cmath>
#include <string>

#include "core/complex.h"

namespace ibrsim {

// kNone: no negative-sequence current is commanded (balanced currents).
// kVde4120: VDE-AR-N 4120 §10.2.3 (and 4110/4130): I2 = K2·U2 leading U2 by 90° (inductive,
//           as a synchronous machine's X2).
// kIeee2800: IEEE 2800-2022 §7.2.2.3: I2 leading U2 by 90°..100°, the angle a parameter.
enum class NegativeSequenceLaw { kNone, kVde4120, kIeee2800 };
// Which sequence keeps its command when the phase-current limit binds.
enum class CurrentPriority { kPositive, kProportional };

std::string to_string(NegativeSequenceLaw law);
std::string to_string(CurrentPriority priority);

struct NegativeSequenceParams {
  NegativeSequenceLaw law = NegativeSequenceLaw::kNone;
  double k2 = 2.0;          // converter pu current per pu voltage; scenario default = lvrt.k_q
  double angle_deg = 90.0;  // I2 leads V2 by this (vde4120: 90 fixed; ieee2800: key, 90..100)
  CurrentPriority priority = CurrentPriority::kPositive;
};

// The angle by which the commanded I2 leads U2: 90° for vde4120 whatever angle_deg holds,
// angle_deg for ieee2800.
double negative_sequence_angle_deg(const NegativeSequenceParams& p);

// I2 command (negative-sequence phasor, phase-a reference, converter base) for the measured
// negative-sequence voltage u2 (pu phasor): none 0; else k2·u2·e^{j·angle} (SPEC §2b: I2 =
// j·K2·V2 at 90°). The law acts continuously, with no dead band and independent of the LVRT
// mode: in balanced operation U2 = 0 and so is the command.
Complex negative_sequence_command(const NegativeSequenceParams& p, Complex u2_pu);
// The same with e^{j·angle} given (negative_sequence_rotation(p), computed once), for a caller
// that commands every step.
Complex negative_sequence_command(const NegativeSequenceParams& p, Complex u2_pu, Complex rotation);
// e^{j·negative_sequence_angle_deg(p)}.
Complex negative_sequence_rotation(const NegativeSequenceParams& p);

// The phase-a, -b and -c phasors of positive- and negative-sequence phasors i1, i2 (zero
// sequence absent): a: i1 + i2; b: a²·i1 + a·i2; c: a·i1 + a²·i2.
struct PhaseCurrents {
  Complex a, b, c;
};
PhaseCurrents phase_currents(Complex i1, Complex i2);

// The largest phase current magnitude of i1 and i2: max(|i_a|, |i_b|, |i_c|).
double largest_phase_current(Complex i1, Complex i2);

// The phase-current limit: the commands (i1, i2) scaled so that no phase exceeds i_max:
//  kPositive: i1 kept (the LVRT law already holds |i1| <= i_max), i2 scaled by the largest
//             s in [0, 1] with largest_phase_current(i1, s·i2) <= i_max (closed form: the
//             smallest positive root over the three phases of |i1_k + s·i2_k|² = i_max²;
//             s = 0 when |i1| >= i_max leaves no room);
//  kProportional: both scaled by min(1, i_max / largest_phase_current(i1, i2)).
// Both return (i1, i2) unchanged at once when |i1| + |i2|, which bounds every phase, is below
// i_max (by a relative 1e-9, so that the closed form's root is certainly above 1 there), and
// kPositive with i2 = 0.
struct SequenceCurrents {
  Complex i1, i2;
};
// The limit where it may bind (the closed form or the scaling).
SequenceCurrents limit_binding_phase_currents(const NegativeSequenceParams& p, Complex i1,
                                              Complex i2, double i_max);
// Inline: the EMT engine asks every step, and a call across translation units passes the
// complex arguments through the stack.
inline SequenceCurrents limit_phase_currents(const NegativeSequenceParams& p, Complex i1,
                                             Complex i2, double i_max) {
  const double n1 = std::norm(i1), n2 = std::norm(i2);
  if ((n2 == 0.0 && p.priority == CurrentPriority::kPositive) ||
      n1 + n2 + 2.0 * std::sqrt(n1 * n2) < i_max * i_max * (1.0 - 1e-9))
    return {i1, i2};
  return limit_binding_phase_currents(p, i1, i2, i_max);
}

}  // namespace ibrsim
