#include "emt/sequence_meter.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace ibrsim {

SequenceMeter::SequenceMeter(std::size_t devices, double period_s)
    : devices_(devices),
      dt_(period_s / kSamples),
      back_(kSamples),
      ring_(kSamples * kSums * devices, 0.0),
      sum_(kSums * devices, 0.0),
      values_(3 * kValues * devices, 0.0),
      buf_{values_.data(), values_.data() + kValues * devices,
           values_.data() + 2 * kValues * devices} {
  IBRSIM_CHECK(period_s > 0.0, "a meter needs a period");
  for (int k = 0; k < kSamples; ++k)
    back_[static_cast<std::size_t>(k)] = unit_phasor(-2.0 * kPi * k / kSamples);
}

void SequenceMeter::take(long j, const double* const x[3], const double w[3]) {
  if (devices_ == 0) return;  // a circuit without metered devices: empty rings
  const auto slot = static_cast<std::size_t>(((j % kSamples) + kSamples) % kSamples);
  const Complex back = back_[slot];
  double* row = &ring_[slot * kSums * devices_];
  for (std::size_t d = 0; d < devices_; ++d) {
    const std::size_t o = kValues * d;
    double* s = &sum_[kSums * d];
    double* r = row + kSums * d;
    for (std::size_t k = 0; k < 3; ++k, s += 5, r += 5) {
      const double v = w[0] * x[0][o + k] + w[1] * x[1][o + k] + w[2] * x[2][o + k];
      const double i = w[0] * x[0][o + 3 + k] + w[1] * x[1][o + 3 + k] + w[2] * x[2][o + 3 + k];
      const double y[5] = {v * back.real(), v * back.imag(), i * back.real(), i * back.imag(),
                           i * i};
      for (int m = 0; m < 5; ++m) {
        s[m] += y[m] - r[m];
        r[m] = y[m];
      }
    }
  }
  // Once a cycle the sums are added up again from the ring: no round-off accumulates.
  if (slot + 1 == static_cast<std::size_t>(kSamples)) {
    std::fill(sum_.begin(), sum_.end(), 0.0);
    for (std::size_t k = 0; k < static_cast<std::size_t>(kSamples); ++k) {
      const double* r = &ring_[k * kSums * devices_];
      for (std::size_t m = 0; m < sum_.size(); ++m) sum_[m] += r[m];
    }
  }
}

void SequenceMeter::take_at(long j, double tj) {
  const double* now = buf_[0];
  const double* x[3] = {now, now, now};
  double w[3] = {1.0, 0.0, 0.0};
  bool linear = false;
  if (steps_ >= 2) {
    // Lagrange through the last three steps (t2 < t1 < t0): a sinusoid's sample within
    // (ω0·h)³/16 of it (3e-8 of the amplitude at 20 µs and 60 Hz; a straight line's (ω0·h)²/8,
    // 7e-6).
    const double t0 = t_[0], t1 = t_[1], t2 = t_[2];
    x[1] = buf_[1];
    x[2] = buf_[2];
    w[0] = (tj - t1) * (tj - t2) / ((t0 - t1) * (t0 - t2));
    w[1] = (tj - t0) * (tj - t2) / ((t1 - t0) * (t1 - t2));
    w[2] = (tj - t0) * (tj - t1) / ((t2 - t0) * (t2 - t1));
    // Evenly spaced steps give weights within [−1/8, 1], a step ten times its predecessor within
    // ±3; one after a step 30 times shorter (shortened to a current zero, 1 ns) makes the parabola
    // a difference quotient over that step, which a switching's jump in it would blow up: then
    // the straight line between the last two steps.
    if (std::max({std::fabs(w[0]), std::fabs(w[1]), std::fabs(w[2])}) > 8.0) linear = true;
  }
  if (linear || steps_ == 1) {
    x[2] = now;
    w[2] = 0.0;
    const double a = std::clamp((tj - t_[1]) / (t_[0] - t_[1]), 0.0, 1.0);
    x[1] = buf_[1];
    w[0] = a;
    w[1] = 1.0 - a;
  }
  take(j, x, w);
}

double* SequenceMeter::input(double t) {
  if (has_now_ && !(t > t_[0])) return buf_[0];  // no time passed: the values replaced
  return buf_[2];                                // the oldest, the next step's
}

void SequenceMeter::step(double t) {
  if (!has_now_ || t > t_[0]) {
    // The buffers turn: the oldest (written by the caller) becomes the last step's.
    double* oldest = buf_[2];
    buf_[2] = buf_[1];
    buf_[1] = buf_[0];
    buf_[0] = oldest;
    t_[2] = t_[1];
    t_[1] = t_[0];
    t_[0] = t;
    if (has_now_) steps_ = std::min(steps_ + 1, 2);
    has_now_ = true;
  }
  const double tol = 1e-9 * dt_;
  for (double tj = instant(next_); tj <= t + tol; tj = instant(++next_)) take_at(next_, tj);
}

SequenceMeter::Reading SequenceMeter::reading(std::size_t device) const {
  IBRSIM_CHECK(device < devices_, "no such metered device");
  // A sinusoid Re(X·e^{jω0t}) averages to X/2 times e^{−jω0t} over a cycle.
  const double* s = &sum_[kSums * device];
  const double n = kSamples;
  Reading r{};
  for (int k = 0; k < 3; ++k, s += 5) {
    r.v[k] = 2.0 * Complex(s[0], s[1]) / n;
    r.i[k] = 2.0 * Complex(s[2], s[3]) / n;
    r.i_rms[k] = std::sqrt(std::max(2.0 * s[4] / n, 0.0));
  }
  return r;
}

}  // namespace ibrsim
