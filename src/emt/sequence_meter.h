// The EMT engine's sequence meters (a scenario with an unbalanced fault): per device the
// one-cycle DFT of its bus's three phase voltages and of its three phase currents, and the mean
// of each phase current's square, as PSCAD's on-line FFT takes them: a fixed number of samples
// per cycle at the instants j·T/N (not every step), each interpolated through the last three
// steps (a parabola; the straight line between the last two after a very short step), and the
// window exactly the last N samples (one period). A pure sinusoid's
// phasor is then exact (the N-point DFT of a sampled sinusoid), its DC offset and harmonics up to
// the (N−2)th cancel, and e^{−jω0·t_j} = e^{−j2πj/N} is a table. docs/MODEL.md §16.
#pragma once

#include <cstddef>
#include <vector>

#include "core/complex.h"

namespace ibrsim {

class SequenceMeter {
 public:
  static constexpr int kSamples = 128;  // per cycle
  // A device's instantaneous values: v_a, v_b, v_c, i_a, i_b, i_c.
  static constexpr std::size_t kValues = 6;

  SequenceMeter(std::size_t devices, double period_s);
  SequenceMeter(const SequenceMeter&) = delete;
  SequenceMeter& operator=(const SequenceMeter&) = delete;

  // The last cycle before t = 0: `values(t, out)` writes every device's kValues at t (the
  // steady state's sinusoids), sampled at the N instants before 0.
  template <class Values>
  void prime(Values values) {
    std::vector<double> x(kValues * devices_);
    for (long j = -kSamples; j < 0; ++j) {
      values(instant(j), x.data());
      const double* same[3] = {x.data(), x.data(), x.data()};
      const double w[3] = {1.0, 0.0, 0.0};
      take(j, same, w);
    }
    next_ = 0;
  }
  // The step that ended at t: the caller writes every device's kValues into input(t)
  // (kValues·devices), then step(t) takes the samples whose instants the step passed,
  // interpolated (quadratic) through the last three steps' values. The first step takes the
  // samples due at t from its values.
  double* input(double t);
  void step(double t);
  // Whether a step ending at t must be given: a sample is due within `span` after t. With
  // span = twice the longest step, the steps left out are none of the three around a sample.
  bool wants(double t, double span) const { return instant(next_) <= t + span + 1e-9 * dt_; }
  // The samples taken so far (their count changes when the reading may have).
  long samples() const { return next_; }

  // One device's reading: the phasors of its three phase voltages and currents (a sinusoid
  // Re(X·e^{jω0t}) gives X) and each phase current's one-cycle rms on the peak base,
  // √(2·mean(i²)) (a sinusoid of amplitude I gives I).
  struct Reading {
    Complex v[3], i[3];
    double i_rms[3];
  };
  Reading reading(std::size_t device) const;

  // The instant of sample j: j·T/N.
  double instant(long j) const { return static_cast<double>(j) * dt_; }

 private:
  // Sample j = Σ w[m]·x[m], replacing the one a cycle older.
  void take(long j, const double* const x[3], const double w[3]);
  // Sample j at its instant tj ≤ the last step's end, from the last three steps' values.
  void take_at(long j, double tj);
  std::size_t devices_;
  double dt_;
  std::vector<Complex> back_;  // e^{−j2πk/N}
  // Per sample slot and device: Re and Im of v·e^{−jω0t} and of i·e^{−jω0t} per phase, and i²
  // (kSums); sum_: their sums over the window.
  static constexpr std::size_t kSums = 15;
  std::vector<double> ring_, sum_;
  // The last step's values (buf_[0], at t_[0]) and the two before (buf_[1] at t_[1], buf_[2] at
  // t_[2]), in values_; steps_: how many of those two there are. SequenceMeter is not copied.
  std::vector<double> values_;
  double* buf_[3];
  double t_[3] = {0.0, 0.0, 0.0};
  int steps_ = 0;
  bool has_now_ = false;
  long next_ = 0;  // the next sample's index
};

}  // namespace ibrsim
