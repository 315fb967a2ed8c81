#include "control/negative_sequence.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace ibrsim {

namespace {
// a = e^{j2π/3} and a² = e^{-j2π/3}.
const Complex kA = unit_phasor(2.0 * kPi / 3.0);
const Complex kA2 = unit_phasor(-2.0 * kPi / 3.0);

// The largest s >= 0 with |x + s·y|² <= i_max², for |x| <= i_max: the positive root of
// |y|²·s² + 2·Re(x·conj(y))·s + (|x|² − i_max²) = 0 (+∞ when y = 0; 0 when |x| >= i_max and
// the current grows with s).
double room_for(Complex x, Complex y, double i_max) {
  const double a = std::norm(y);
  if (a == 0.0) return std::numeric_limits<double>::infinity();
  const double b = 2.0 * (x * std::conj(y)).real();
  const double c = std::norm(x) - i_max * i_max;
  if (c >= 0.0) return b < 0.0 && c == 0.0 ? -b / a : 0.0;
  const double root_disc = std::sqrt(b * b - 4.0 * a * c);
  // The two forms of the same root, each free of cancellation on its side of b = 0.
  return b <= 0.0 ? (-b + root_disc) / (2.0 * a) : -2.0 * c / (b + root_disc);
}
}  // namespace

std::string to_string(NegativeSequenceLaw law) {
  switch (law) {
    case NegativeSequenceLaw::kNone:
      return "none";
    case NegativeSequenceLaw::kVde4120:
      return "vde4120";
    case NegativeSequenceLaw::kIeee2800:
      return "ieee2800";
  }
  return "?";
}

std::string to_string(CurrentPriority priority) {
  return priority == CurrentPriority::kPositive ? "positive" : "proportional";
}

double negative_sequence_angle_deg(const NegativeSequenceParams& p) {
  return p.law == NegativeSequenceLaw::kIeee2800 ? p.angle_deg : 90.0;
}

Complex negative_sequence_rotation(const NegativeSequenceParams& p) {
  return unit_phasor(deg_to_rad(negative_sequence_angle_deg(p)));
}

Complex negative_sequence_command(const NegativeSequenceParams& p, Complex u2_pu,
                                  Complex rotation) {
  if (p.law == NegativeSequenceLaw::kNone) return {0.0, 0.0};
  return p.k2 * u2_pu * rotation;
}

Complex negative_sequence_command(const NegativeSequenceParams& p, Complex u2_pu) {
  if (p.law == NegativeSequenceLaw::kNone) return {0.0, 0.0};
  return negative_sequence_command(p, u2_pu, negative_sequence_rotation(p));
}

PhaseCurrents phase_currents(Complex i1, Complex i2) {
  return {i1 + i2, kA2 * i1 + kA * i2, kA * i1 + kA2 * i2};
}

double largest_phase_current(Complex i1, Complex i2) {
  const PhaseCurrents ph = phase_currents(i1, i2);
  return std::max({std::abs(ph.a), std::abs(ph.b), std::abs(ph.c)});
}

SequenceCurrents limit_binding_phase_currents(const NegativeSequenceParams& p, Complex i1,
                                              Complex i2, double i_max) {
  if (p.priority == CurrentPriority::kProportional) {
    const double peak = largest_phase_current(i1, i2);
    const double scale = peak > i_max ? i_max / peak : 1.0;
    return {scale * i1, scale * i2};
  }
  // Phase k carries i1_k + s·i2_k with i1_k = i1·{1, a², a} and i2_k = i2·{1, a, a²}.
  const std::array<std::pair<Complex, Complex>, 3> phases{
      {{i1, i2}, {kA2 * i1, kA * i2}, {kA * i1, kA2 * i2}}};
  double s = 1.0;
  for (const auto& [x, y] : phases) s = std::min(s, room_for(x, y, i_max));
  return {i1, s * i2};
}

}  // namespace ibrsim
