// The EMT engine's sequence meters (emt/sequence_meter.h): 128 samples a cycle at fixed
// instants, interpolated between the steps, the window exactly one period.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "core/complex.h"
#include "emt/sequence_meter.h"

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);  // a = e^{j2π/3}
constexpr double kF = 60.0, kW0 = 2.0 * kPi * kF;

// Phase k's phasor of the sequences (x0, x1, x2): x0 + a^{−k}·x1 + a^{k}·x2 (V_b lags V_a).
Complex phase(Complex x0, Complex x1, Complex x2, int k) {
  const Complex lag = std::pow(std::conj(kA), k), lead = std::pow(kA, k);
  return x0 + lag * x1 + lead * x2;
}

struct Signals {
  Complex v0, v1, v2, i0, i1, i2;
  double v_dc = 0.0;  // a DC offset on phase a's voltage
  void at(double t, double* x) const {
    const Complex rot = std::polar(1.0, kW0 * t);
    for (int k = 0; k < 3; ++k) {
      x[k] = std::real(phase(v0, v1, v2, k) * rot) + (k == 0 ? v_dc : 0.0);
      x[3 + k] = std::real(phase(i0, i1, i2, k) * rot);
    }
  }
};

// Fortescue of the reading (amplitude-invariant).
Complex positive(const Complex x[3]) {
  return (x[0] + kA * x[1] + kA * kA * x[2]) / 3.0;
}
Complex negative(const Complex x[3]) {
  return (x[0] + kA * kA * x[1] + kA * x[2]) / 3.0;
}

// Runs the meter over `cycles` of steps h (primed with the same signals) and returns its reading.
SequenceMeter::Reading run(const Signals& s, double h, double t_end, bool prime = true) {
  SequenceMeter m(1, 1.0 / kF);
  if (prime) m.prime([&](double t, double* x) { s.at(t, x); });
  const auto steps = static_cast<long>(std::llround(t_end / h));
  for (long n = 0; n <= steps; ++n) {
    const double t = static_cast<double>(n) * h;
    s.at(t, m.input(t));
    m.step(t);
  }
  return m.reading(0);
}

// U1 = 0.9∠20°, U2 = 0.2∠−35°, U0 = 0.05∠10°; I1 = 0.8∠−10°, I2 = 0.3∠60°. Hand values: the
// phase currents' magnitudes² = 0.64 + 0.09 + 2·0.8·0.3·cos Δ with Δ = 70° (a), 50° (b: I1 at
// −130°, I2 at 180°), 170° (c: I1 at 110°, I2 at −60°): the largest √(0.73 + 0.48·cos 50°) =
// 1.019065.
Signals unbalanced() {
  const auto deg = [](double m, double a) { return std::polar(m, a * kPi / 180.0); };
  return {deg(0.05, 10), deg(0.9, 20), deg(0.2, -35), 0.0, deg(0.8, -10), deg(0.3, 60)};
}

TEST(SequenceMeter, KnownSequencesOfSinusoidsSampledBetweenTheSteps) {
  const Signals s = unbalanced();
  // 20 µs steps at 60 Hz: 833⅓ a cycle, the samples every 130.2 µs between them; the reading
  // at 0.25 s (a sample instant is not a step's end) and at a step's end 1 s later.
  for (const double t_end : {0.25, 1.25}) {
    const SequenceMeter::Reading r = run(s, 20e-6, t_end);
    EXPECT_NEAR(std::abs(positive(r.v)), 0.9, 1e-6) << t_end;
    EXPECT_NEAR(std::abs(negative(r.v)), 0.2, 1e-6) << t_end;
    EXPECT_NEAR(std::abs(positive(r.i)), 0.8, 1e-6) << t_end;
    EXPECT_NEAR(std::abs(negative(r.i)), 0.3, 1e-6) << t_end;
    EXPECT_NEAR(std::abs((r.v[0] + r.v[1] + r.v[2]) / 3.0), 0.05, 1e-6) << t_end;
    EXPECT_NEAR(std::arg(negative(r.i)) - std::arg(negative(r.v)), (60.0 + 35.0) * kPi / 180.0,
                1e-6);
    EXPECT_NEAR(std::max({r.i_rms[0], r.i_rms[1], r.i_rms[2]}),
                std::sqrt(0.73 + 0.48 * std::cos(50.0 * kPi / 180.0)), 1e-6);
    EXPECT_NEAR(r.i_rms[0], std::sqrt(0.73 + 0.48 * std::cos(70.0 * kPi / 180.0)), 1e-6);
    EXPECT_NEAR(r.i_rms[2], std::sqrt(0.73 + 0.48 * std::cos(170.0 * kPi / 180.0)), 1e-6);
  }
}

// The window is exactly one period: a DC offset cancels, and irregular steps (the engine's steps
// shortened to a current zero, or 200 µs ones, several samples a step) read the same.
TEST(SequenceMeter, DcOffsetAndIrregularStepsCancel) {
  Signals s = unbalanced();
  s.v_dc = 0.4;
  SequenceMeter m(1, 1.0 / kF);
  m.prime([&](double t, double* x) { s.at(t, x); });
  double t = 0.0;
  for (int n = 0; t < 0.3; ++n) {
    s.at(t, m.input(t));
    m.step(t);
    // (A long step right after a short one takes the straight line: the next test.)
    t += (n % 7 == 3 && n % 11 != 4) ? 3.1e-6 : (n % 11 == 5 ? 200e-6 : 20e-6);
  }
  const SequenceMeter::Reading r = m.reading(0);
  EXPECT_NEAR(std::abs(positive(r.v)), 0.9, 1e-5);
  EXPECT_NEAR(std::abs(negative(r.v)), 0.2, 1e-5);
  EXPECT_NEAR(std::abs(negative(r.i)), 0.3, 1e-5);
}

// A step shortened to 1 ns (to a current zero) with a switching's jump in it: the next sample
// is not the parabola through it (a difference quotient over 1 ns, 1e4 times the jump) but the
// straight line between the last two steps; a cycle after the jump (a DC step on phase a) the
// reading is the sinusoids' again.
TEST(SequenceMeter, AJumpInAShortStepDoesNotBlowUpTheSample) {
  Signals s = unbalanced();
  SequenceMeter m(1, 1.0 / kF);
  m.prime([&](double t, double* x) { s.at(t, x); });
  // Sample 768 is at 0.1 s (six cycles): the steps 20 µs to 0.09998 s, one of 10 µs, the 1 ns
  // one (the jump), then 20 µs ones: the sample lies in the step after the short one.
  const double h = 20e-6, t_jump = 0.1 - 10e-6 + 1e-9;
  ASSERT_NEAR(m.instant(768), 0.1, 1e-15);
  std::vector<double> times;
  for (int n = 0; n <= 4999; ++n) times.push_back(n * h);
  times.push_back(0.1 - 10e-6);
  times.push_back(t_jump);
  for (int n = 1; n <= 5000; ++n) times.push_back(t_jump + n * h);
  double worst = 0.0;
  for (const double t : times) {
    s.v_dc = t >= t_jump ? 0.5 : 0.0;
    s.at(t, m.input(t));
    m.step(t);
    if (t > t_jump && t < t_jump + 1.0 / kF) {
      const SequenceMeter::Reading r = m.reading(0);
      worst = std::max(worst, std::abs(positive(r.v)));
    }
  }
  // 0.9 and at most the jump's own 0.5·(2/3)·(k/N) on the positive sequence.
  EXPECT_LT(worst, 0.9 + 0.5 * 2.0 / 3.0 + 1e-6);
  const SequenceMeter::Reading r = m.reading(0);
  EXPECT_NEAR(std::abs(positive(r.v)), 0.9, 1e-6);
  EXPECT_NEAR(std::abs(negative(r.v)), 0.2, 1e-6);
}

// Unprimed, the first cycle is the meter's fill: a third of a cycle in, a third of the
// sinusoid's phasor (the samples of the instants before 0 are zero).
TEST(SequenceMeter, UnprimedFillsOverTheFirstCycle) {
  Signals s{};
  s.v1 = 1.0;
  const SequenceMeter::Reading r = run(s, 1.0 / kF / 384.0, 1.0 / kF / 3.0 - 1e-12, false);
  // Samples 0..42 of 128 taken: 43/128 of the phasor.
  EXPECT_NEAR(std::abs(positive(r.v)), 43.0 / 128.0, 1e-6);
}

}  // namespace
}  // namespace ibrsim
