// The grid-following converter as a device (devices/device.h): the SRF-PLL (eq. 1), the
// measurement lags, the LVRT laws and the Fig. 11 switching logic, the transport delay, the
// current response and the DC link, with one set of control equations (gfl_control.h) behind
// both faces.
//  - Phasor face: 10 variables (12 with a DC link): δ_c, x_i; the measured PLL-frame voltage
//    U_cd,m, U_cq,m (lag T_m); two transport-delay stages of the command (T_d/2 each); the
//    current I_cd, I_cq (lag T_i); u_dc and the DC-PI integrator. A lag with a zero time
//    constant is the algebraic x = u, so zero dynamics is the ideal converter of eq. (13).
//  - EMT face: "averaged", a voltage source behind the filter with dq current PIs (internal-
//    model control, closed loop = the lag T_i), or "ideal_current_source", the command through
//    the lag T_i injected directly; an exact transport delay; the PLL, filters and DC link
//    integrated at the EMT step.
//  - Guards: LVRT entry, recovery, sag during the exit hold, hold expiry, the activation timer,
//    the release (two guards, θ_v − thr and θ_v + thr, so that θ_v crossing zero inside one step
//    cannot step over it), and the kinks of the limiters, the chopper and the DC PI's clamp.
#pragma once

#include <deque>
#include <vector>

#include "control/ddsrf.h"
#include "control/negative_sequence.h"
#include "core/per_unit.h"
#include "devices/device.h"
#include "devices/gfl_converter/gfl_control.h"
#include "network/three_phase.h"

namespace ibrsim {

// The current command of both sequences (converter base): the positive sequence in the PLL
// frame, the negative sequence in its conjugate frame (control/ddsrf.h).
struct SequenceCommand {
  DqCurrent i1;
  Complex i2;
};

// A first-order update's coefficient for the last dt (the EMT face's, gfl_converter_emt.cc:
// every step but the shortened ones has the same dt).
struct EmtLagCache {
  double dt = -1.0, a = 0.0;
};

class GflConverter final : public Device {
 public:
  // Variables of the phasor face, in order; the DC-link ones exist only with a DC link.
  enum Var : int {
    kDelta = 0,
    kPllIntegrator,
    kUdMeas,
    kUqMeas,
    kDelay1D,
    kDelay1Q,
    kDelay2D,
    kDelay2Q,
    kId,
    kIq,
    kUdc,
    kDcIntegrator,
  };
  // Output channels, in order (u_dc_pu only with a DC link).
  enum Channel : int {
    kChDelta = 0,
    kChOmega,
    kChThetaV,
    kChU,
    kChP,
    kChQ,
    kChId,
    kChIq,
    kChLvrt,
    kChDecoupled,
    kChI,
    kChUdc,
  };

  GflConverter(const GflConverterParams& p, const SystemBase& base);

  const char* kind() const override { return "converter"; }
  const GflConverterParams& params() const { return p_; }
  const LvrtLogic& logic() const { return logic_; }
  LvrtLogic& logic() { return logic_; }
  double delta0_rad() const { return delta0_; }
  // How far the LVRT levels were shifted at the operating point (U_0 − 1 when the dip is
  // measured against the pre-fault voltage; else 0): the recovery band shifts with them.
  double lvrt_shift_pu() const { return lvrt_shift_pu_; }
  LvrtReference lvrt_reference() const { return reference_; }

  int steady_size() const override { return 1; }
  bool steady_guess(const Thevenin& alone, double* x, Complex* v_guess) const override;
  Complex steady_equations(Complex v, const double* x, double* r) const override;
  void set_operating_point(Complex v, const double* x) override;
  Complex operating_injection() const override;

  const std::vector<VariableInfo>& rms_variables() const override { return vars_; }
  void rms_initial(double* y) const override;
  Complex rms_residual(double t, Complex v, const double* y, const double* yp,
                       double* r) const override;
  RmsPattern rms_pattern() const override;
  // A negative-sequence law (lvrt.negative_sequence) makes the converter a negative-sequence
  // source in the RMS engine: 8 more variables after the others, in the negative-sequence
  // network's phasor frame (phase a, converter base): the measured V2 (lag T_m), the two
  // transport-delay stages of the I2 command and I2 (lag T_i); the command is
  // negative_sequence_command of the measured V2, limited with the positive-sequence command
  // by limit_phase_currents (control/negative_sequence.h).
  bool rms_negative_sequence_source() const override { return neg_off_ >= 0; }
  Complex rms_residual_unbalanced(double t, Complex v, Complex v2, const double* y,
                                  const double* yp, double* r, Complex* i2) const override;
  void rms_guards(double t, Complex v, const double* y, double* g) const override;
  std::string rms_settle(double t, Complex v, const double* y) override;
  void rms_outputs(double t, Complex v, const double* y, double* out) const override;
  std::string rms_describe(Complex v, const double* y) const override;

  void emt_validate(const EmtAttachment& a) const override;
  std::vector<EmtStepLimit> emt_step_limits(const EmtAttachment& a) const override;
  void emt_attach(const EmtAttachment& a) override;
  void emt_before_step(double t_next) override;
  void emt_measure(double dt) override;
  void emt_advance(double dt) override;
  void emt_guards(double t, double* g) const override;
  std::string emt_settle(double t) override;
  void emt_outputs(double t, double* out, bool metered_only) const override;
  std::string emt_check() const override;
  std::string emt_describe() const override;
  bool emt_bus_currents(double i_abc[3]) const override;

  const std::vector<GuardInfo>& guards() const override { return guards_; }
  std::string fire(int k, int direction, double t) override;
  std::string on_fault_cleared(double t) override;
  const std::vector<ChannelInfo>& channels() const override { return channels_; }

 private:
  enum Guard : int {
    kGuardEntry,
    kGuardRecovered,
    kGuardSagDuringHold,
    kGuardHoldExpired,
    kGuardActivationDue,
    kGuardReleaseAbove,
    kGuardReleaseBelow,
    kGuardLeftBandAbove,
    kGuardLeftBandBelow,
    kGuardReleaseHoldExpired,
    kGuardQSaturation,
    kGuardDLimit,
    kGuardChopper,
    kGuardDcClamp,
  };
  // What the control and its logic see, from either face.
  struct Signals {
    Complex u_pll;  // PCC voltage in the PLL frame, U_cd + j·U_cq
    Complex rot;    // e^{jδ_c}: PLL frame -> grid frame
    double delta = 0.0, omega = 0.0;
    double u_meas = 0.0, theta_meas = 0.0;  // measured (filtered) U, θ_v
    DqCurrent i;                            // actual current, PLL frame, converter base
    double u_dc = 1.0, x_dc = 0.0, i_d_ref = 0.0;
  };
  Signals rms_signals(Complex v, const double* y) const;
  Signals emt_signals() const;
  // `kinks`: also the limiter kinks (the EMT face has no use for them: constant 1).
  void guard_values(double t, const Signals& s, double* g, bool kinks = true) const;
  std::string settle(double t, const Signals& s);
  void outputs(const Signals& s, double* out, bool metered_only = false) const;
  std::string describe(const Signals& s) const;

  GflConverterParams p_;
  SystemBase base_;
  double k_;  // S_c / S_b
  std::vector<VariableInfo> vars_;
  int neg_off_ = -1;  // the first negative-sequence variable (-1: no negative-sequence law)
  std::vector<ChannelInfo> channels_;
  std::vector<GuardInfo> guards_;
  std::vector<Guard> guard_ids_;  // the Guard of each entry of guards_

  // Operating point.
  Complex v0_;
  double delta0_ = 0.0;
  DqCurrent i0_;
  bool lvrt0_ = false;
  double p_in_ = 0.0;  // DC source power held at its pre-fault value (converter pu)
  double lvrt_shift_pu_ = 0.0;
  LvrtReference reference_;  // as given (p_.lvrt holds the levels in force)

  LvrtLogic logic_;

  // EMT face.
  struct Emt {
    EmtCircuit* circuit = nullptr;
    int node[3] = {-1, -1, -1};
    int source[3] = {-1, -1, -1};  // averaged: the filter's source elements
    double w0 = 0.0, h = 0.0;
    double delta = 0.0, xi = 0.0, ud_m = 0.0, uq_m = 0.0, id = 0.0, iq = 0.0;
    double udc = 1.0, xdc = 0.0;
    double x_d = 0.0, x_q = 0.0;  // current PIs' integrators
    Complex e_dq;                 // converter voltage, PLL frame
    Complex u;                    // measured PCC voltage, PLL frame, at the last sample
    Complex rot;                  // e^{j(ω0·t + δ_c)} at the last sample
    RotatingFrame frame;          // that frame, advanced to each step's end before it
    double omega = 0.0;
    double u_meas = 0.0, theta_meas = 0.0;  // the filtered U, θ_v at the last sample
    Complex w0h;                            // e^{j·ω0·h}
    std::deque<SequenceCommand> delay;      // exact transport delay of the command
    bool limiting = false;                  // the fast current limit acted in the last step
    // Under unbalance (docs/MODEL.md §16; `dual`: the scenario has an unbalanced fault, a
    // negative-sequence law or a DDSRF PLL): the DDSRF decoupling of the PCC voltage and of the
    // current (control/ddsrf.h; the current's for the channels), the negative-sequence current
    // loop in the frame −θ (written
    // in the conjugate frame: its values are phasors times the positive frame's rotation), the
    // averaged model's filter three-wire (a coupled source with an open zero sequence).
    bool dual = false;
    int filter = -1;       // dual, averaged: the filter's coupled-source group
    double f_ddsrf = 0.0;  // the DDSRF filters' cut-off (Hz)
    DdsrfState vd, cd;     // the voltage's and the current's filters
    Complex u_p, u_n;      // decoupled PCC voltage, positive and negative frames
    Complex un_m;          // the measured (lag T_m) negative-sequence voltage
    Complex i2;            // negative-sequence current (ideal: lagged command; averaged:
                           // decoupled measurement), negative frame, converter base
    Complex x_n;           // the negative-sequence current PI's integrator
    Complex e_n;           // negative-sequence converter voltage, negative frame
    Complex ns_rot;        // e^{j·angle} of the negative-sequence law (fixed)
    // The exact first-order updates' 1 − e^{−dt/τ} for the last dt (every step but the
    // shortened ones has the same): the measurement lag, the current lag, the DDSRF filters.
    EmtLagCache lag_m, lag_i, lag_f;
  } emt_;
  // The dual-sequence parts of the EMT face.
  void emt_attach_dual(const EmtAttachment& a, Complex i_sys);
  void emt_measure_dual(double dt);
  double emt_advance_averaged_dual(double dt, const SequenceCommand& cmd);
};

}  // namespace ibrsim
