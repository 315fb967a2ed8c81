#include "emt/emt_engine.h"

#include <chrono>
#include <cmath>
#include <deque>
#include <optional>
#include <tuple>

#include <fmt/format.h>

#include "analysis/metrics.h"
#include "core/error.h"
#include "emt/circuit.h"
#include "network/thevenin.h"
#include "rms/ports.h"
#include "rms/steady_state.h"

namespace ibrsim {

namespace {

constexpr double kTwoPiThird = 2.0 * kPi / 3.0;
constexpr double kSmallR = 1e-6;  // stands for an ideal source or a bolted switch

// e^{−j·k·2π/3}: phase k of a balanced set lags phase a by k·120°. The transforms below take one
// sincos per call and rotate by these constants (the trigonometric functions were half of the
// EMT engine's time when each phase took its own).
const Complex kPhaseShift[3] = {Complex(1.0, 0.0), unit_phasor(-kTwoPiThird),
                                unit_phasor(-2.0 * kTwoPiThird)};

// Instantaneous values of the three phases of a balanced phasor set (amplitude-invariant pu):
// out[k] = Re(x·e^{j(wt − k·2π/3)}).
void phase_values(Complex x, double wt, double out[3]) {
  const Complex r = x * unit_phasor(wt);
  for (int k = 0; k < 3; ++k) out[k] = std::real(r * kPhaseShift[k]);
}

// Phase k alone.
double phase_value(Complex x, double wt, int k) {
  return std::real(x * unit_phasor(wt) * kPhaseShift[k]);
}

// Amplitude-invariant Park transform to a frame at angle th: x_d + j·x_q.
Complex park(const double abc[3], double th) {
  Complex s = 0.0;
  for (int k = 0; k < 3; ++k) s += abc[k] * std::conj(kPhaseShift[k]);
  return s * std::conj(unit_phasor(th)) * (2.0 / 3.0);
}

// A three-phase element: one EmtCircuit element per phase, and its phasor current for the start.
struct Phased {
  int el[3];
  Complex i0;  // phasor current a -> b at t = 0
};

// The converter's control state, integrated by the engine at the EMT step.
struct ConverterState {
  double delta, xi, ud_m, uq_m, id, iq, udc = 1.0, xdc = 0.0;
  // Averaged model: the filter's source elements, the current PIs' integrators, the voltage.
  int source[3] = {-1, -1, -1};
  double x_d = 0.0, x_q = 0.0;
  Complex e_dq;
  std::deque<DqCurrent> delay;  // exact transport delay of the command
  LvrtLogic logic;
  double p_in = 0.0;
};

}  // namespace

SimulationResult simulate_emt(const Scenario& s, const EmtOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  const GflConverterParams& conv = s.select_converter(options.converter);
  const std::size_t sel = static_cast<std::size_t>(&conv - s.converters.data());
  const SimulationParams& sim = s.simulation;
  const double w0 = s.base.omega0_rad_s(), h = sim.step_s;
  const Network& net = s.network;
  const std::size_t nb = net.buses.size();

  // Steady state (shared with the RMS engine) and the full phasor solution for the start.
  PortNetwork ports(s);
  const SteadyState ss = solve_steady_state(s, ports);
  // An ideal source (z = 0) stands behind kSmallR here.
  auto source_z = [](const Source& src) {
    return std::abs(src.z_pu) > kZeroImpedancePu ? src.z_pu : Complex(kSmallR, 0.0);
  };
  Eigen::MatrixXcd y_full = admittance_matrix(net);
  Eigen::VectorXcd inj = Eigen::VectorXcd::Zero(static_cast<Eigen::Index>(nb));
  for (const auto& src : net.sources) {
    const auto b = static_cast<Eigen::Index>(src.bus);
    inj(b) += src.u_pu / source_z(src);
    if (std::abs(src.z_pu) <= kZeroImpedancePu) y_full(b, b) += 1.0 / kSmallR;  // not in Y
  }
  for (std::size_t c = 0; c < s.converters.size(); ++c) {
    const auto& cp = s.converters[c];
    const DqCurrent i = ss.converter_i[c];
    inj(static_cast<Eigen::Index>(cp.bus)) +=
        cp.s_mva / s.base.s_base_mva * Complex(i.d, i.q) * unit_phasor(ss.converter_delta[c]);
  }
  for (std::size_t m = 0; m < s.motors.size(); ++m) {
    const auto b = static_cast<Eigen::Index>(s.motors[m].bus);
    y_full(b, b) += motor_admittance_system_pu(s.motors[m], ss.motor_slip[m], s.base.s_base_mva);
  }
  const Eigen::VectorXcd v0 = y_full.fullPivLu().solve(inj);

  // Branches that protection can trip get a breaker at both ends.
  std::vector<bool> breakered(net.branches.size(), false);
  for (const auto& f : s.faults)
    for (std::size_t b : f.trip_branches) breakered[b] = true;
  // The circuit: three nodes per bus, three per fault with a reactance, six per breakered branch
  // (its two line-side ends).
  int nodes = static_cast<int>(3 * nb);
  for (const auto& f : s.faults)
    if (std::fabs(f.z_pu.imag()) > 0.0) nodes += 3;
  const int first_breaker_node = nodes;
  nodes += 6 * static_cast<int>(std::count(breakered.begin(), breakered.end(), true));
  EmtCircuit circuit(nodes);
  auto node = [](std::size_t bus, int k) { return static_cast<int>(3 * bus) + k; };
  std::vector<Phased> elements;
  auto add_impedance = [&](int a_base, int b_base, Complex z, Complex i0) {
    // Series R-L (X > 0), R-C (X < 0) or R (X = 0), one per phase; b_base < 0: to ground.
    Phased p{{0, 0, 0}, i0};
    for (int k = 0; k < 3; ++k) {
      const int a = a_base + k, b = b_base < 0 ? -1 : b_base + k;
      if (z.imag() > 0.0)
        p.el[k] = circuit.add_series_rl(a, b, z.real(), z.imag() / w0);
      else if (z.imag() < 0.0)
        p.el[k] = circuit.add_series_rc(a, b, z.real(), -1.0 / (w0 * z.imag()));
      else
        p.el[k] = circuit.add_resistor(a, b, std::max(z.real(), kSmallR));
    }
    elements.push_back(p);
  };
  auto vbus = [&](std::size_t b) { return v0(static_cast<Eigen::Index>(b)); };
  // A breaker: per phase a switch (closed: kSmallR) in parallel with its open resistance, so that
  // the opened line keeps a (negligible) path to ground and the matrix stays regular.
  constexpr double kBreakerOpenR = 1e4;  // pu: 5 MΩ on 230 kV / 100 MVA, 1e-4 pu leakage
  std::vector<std::vector<int>> breaker_switch(net.branches.size());  // 6 switches per branch
  std::vector<std::pair<int, Complex>> extra_node_v;  // first node of a set, its phasor voltage
  int next_breaker_node = first_breaker_node;
  for (std::size_t bi = 0; bi < net.branches.size(); ++bi) {
    const auto& br = net.branches[bi];
    const Complex i0 = (vbus(br.from) - vbus(br.to)) / br.z_pu;
    int a = node(br.from, 0), b = node(br.to, 0);
    if (breakered[bi]) {
      for (auto [bus_node, line_node, bus] : {std::tuple{a, next_breaker_node, br.from},
                                              std::tuple{b, next_breaker_node + 3, br.to}}) {
        Phased sw{{0, 0, 0}, bus == br.from ? i0 : -i0};
        for (int k = 0; k < 3; ++k) {
          sw.el[k] = circuit.add_switch(bus_node + k, line_node + k, kSmallR, true);
          breaker_switch[bi].push_back(sw.el[k]);
          circuit.add_resistor(bus_node + k, line_node + k, kBreakerOpenR);
        }
        elements.push_back(sw);
        extra_node_v.push_back({line_node, vbus(bus)});
      }
      a = next_breaker_node;
      b = next_breaker_node + 3;
      next_breaker_node += 6;
    }
    add_impedance(a, b, br.z_pu, i0);
    if (br.b_pu > 0.0)
      for (auto [end_node, end] : {std::pair{a, br.from}, std::pair{b, br.to}}) {
        Phased p{{0, 0, 0}, Complex(0.0, br.b_pu / 2.0) * vbus(end)};
        for (int k = 0; k < 3; ++k)
          p.el[k] = circuit.add_capacitor(end_node + k, -1, br.b_pu / 2.0 / w0);
        elements.push_back(p);
      }
  }
  for (const auto& sh : net.shunts)
    add_impedance(node(sh.bus, 0), -1, sh.z_pu, vbus(sh.bus) / sh.z_pu);
  // Grid sources: balanced sets set by the engine before each step (one sincos for the three
  // phases, where a per-phase e(t) function took two each).
  struct GridSource {
    Complex u;
    int el[3];
  };
  std::vector<GridSource> grid_sources;
  for (const auto& src : net.sources) {
    const Complex z = source_z(src);
    Phased p{{0, 0, 0}, (src.u_pu - vbus(src.bus)) / z};
    for (int k = 0; k < 3; ++k)
      p.el[k] = circuit.add_controlled_source(node(src.bus, k), std::max(z.real(), 0.0),
                                              std::max(z.imag(), 0.0) / w0,
                                              phase_value(src.u_pu, 0.0, k));
    elements.push_back(p);
    grid_sources.push_back({src.u_pu, {p.el[0], p.el[1], p.el[2]}});
  }
  // Faults: a switch per phase (on-resistance R_f, or a small one with a series R-L for X_f).
  std::vector<std::array<int, 3>> fault_switch;
  int extra = static_cast<int>(3 * nb);
  for (const auto& f : s.faults) {
    std::array<int, 3> sw{};
    const bool reactive = std::fabs(f.z_pu.imag()) > 0.0;
    for (int k = 0; k < 3; ++k) {
      const int a = node(f.bus, k);
      if (reactive) {
        sw[k] = circuit.add_switch(a, extra + k, kSmallR, false);
      } else {
        sw[k] = circuit.add_switch(a, -1, std::max(f.z_pu.real(), kSmallR), false);
      }
    }
    elements.push_back({{sw[0], sw[1], sw[2]}, 0.0});
    if (reactive) {
      Phased p{{0, 0, 0}, 0.0};
      for (int k = 0; k < 3; ++k)
        p.el[k] = circuit.add_series_rl(extra + k, -1, f.z_pu.real(), f.z_pu.imag() / w0);
      elements.push_back(p);
      extra += 3;
    }
    fault_switch.push_back(sw);
  }
  // The converters. Averaged: a voltage source behind the filter (system base: Z_f·S_b/S_c).
  // Ideal current source: the command injected directly; a current source feeding an inductive
  // network under the trapezoidal rule rings at half the step frequency without damping, and the
  // PLL, which sees the instantaneous voltage, feeds the ringing back, so a resistor at the
  // terminal, whose current the converter adds to its injection from the previous step's
  // voltage, damps it (O(ω·h) on the fundamental).
  constexpr double kDampingR = 20.0;
  std::vector<std::array<int, 3>> conv_source(s.converters.size(), {-1, -1, -1});
  for (std::size_t c = 0; c < s.converters.size(); ++c) {
    const auto& cp = s.converters[c];
    const double k = cp.s_mva / s.base.s_base_mva;
    if (cp.emt_ideal_current_source) {
      Phased p{{0, 0, 0}, vbus(cp.bus) / kDampingR};
      for (int ph = 0; ph < 3; ++ph)
        p.el[ph] = circuit.add_resistor(node(cp.bus, ph), -1, kDampingR);
      elements.push_back(p);
      continue;
    }
    const Complex zf = cp.filter_z_pu / k;
    const Complex i_sys =
        k * Complex(ss.converter_i[c].d, ss.converter_i[c].q) * unit_phasor(ss.converter_delta[c]);
    const Complex e0 = vbus(cp.bus) + zf * i_sys;
    Phased p{{0, 0, 0}, i_sys};
    for (int ph = 0; ph < 3; ++ph)
      conv_source[c][ph] = p.el[ph] = circuit.add_controlled_source(
          node(cp.bus, ph), zf.real(), zf.imag() / w0, phase_value(e0, 0.0, ph));
    elements.push_back(p);
  }
  // Induction motors: the fifth-order model (stator and rotor flux, slip) in the stationary
  // frame, injected as a current like the ideal converter, with the same compensated terminal
  // resistor against the trapezoidal ringing.
  struct MotorState {
    Complex psi_s, psi_r;  // flux linkages (pu·s, motor base), stationary frame
    double slip, t0;
    double lss, lrr, lm, det;
  };
  std::vector<MotorState> ms;
  for (std::size_t m = 0; m < s.motors.size(); ++m) {
    const auto& mp = s.motors[m];
    Phased p{{0, 0, 0}, vbus(mp.bus) / kDampingR};
    for (int ph = 0; ph < 3; ++ph) p.el[ph] = circuit.add_resistor(node(mp.bus, ph), -1, kDampingR);
    elements.push_back(p);
    MotorState x;
    x.slip = ss.motor_slip[m];
    x.t0 = ss.motor_t0[m];
    x.lm = mp.x_m_pu / w0;
    x.lss = (mp.z_s_pu.imag() + mp.x_m_pu) / w0;
    x.lrr = (mp.x_r_pu + mp.x_m_pu) / w0;
    x.det = x.lss * x.lrr - x.lm * x.lm;
    // Steady state at slip s0: I_s = V/Z_m, E = V − Z_s·I_s, I_r = −E/(R_r/s + jX_r).
    const Complex v = vbus(mp.bus), is = v / motor_impedance_pu(mp, x.slip);
    const Complex e = v - mp.z_s_pu * is, ir = -e / Complex(mp.r_r_pu / x.slip, mp.x_r_pu);
    x.psi_s = x.lss * is + x.lm * ir;
    x.psi_r = x.lm * is + x.lrr * ir;
    ms.push_back(x);
  }
  // Stator and rotor currents from the fluxes.
  auto motor_currents = [](const MotorState& x, Complex& is, Complex& ir) {
    is = (x.lrr * x.psi_s - x.lm * x.psi_r) / x.det;
    ir = (x.lss * x.psi_r - x.lm * x.psi_s) / x.det;
  };
  // Initial instantaneous state.
  std::vector<double> vinit(nodes, 0.0);
  for (std::size_t b = 0; b < nb; ++b)
    for (int k = 0; k < 3; ++k) vinit[node(b, k)] = phase_value(vbus(b), 0.0, k);
  for (const auto& [first, v] : extra_node_v)
    for (int k = 0; k < 3; ++k) vinit[first + k] = phase_value(v, 0.0, k);
  // Element currents in element order.
  // (Elements not listed in `elements`, such as the breakers' open resistances, start at 0.)
  std::vector<double> elem_i(static_cast<std::size_t>(circuit.num_elements()), 0.0);
  for (const auto& p : elements)
    for (int k = 0; k < 3; ++k) elem_i[p.el[k]] = phase_value(p.i0, 0.0, k);
  circuit.initialize(0.0, vinit, elem_i);

  // Converter control states from the steady state.
  std::vector<ConverterState> cs(s.converters.size());
  for (std::size_t c = 0; c < s.converters.size(); ++c) {
    const auto& cp = s.converters[c];
    ConverterState& x = cs[c];
    x.delta = ss.converter_delta[c];
    x.xi = 0.0;
    const Complex u_pll = ss.v_port[ports.converter_port(c)] * unit_phasor(-x.delta);
    x.ud_m = u_pll.real();
    x.uq_m = u_pll.imag();
    x.id = ss.converter_i[c].d;
    x.iq = ss.converter_i[c].q;
    const std::size_t n_delay = static_cast<std::size_t>(std::lround(cp.dynamics.delay_s / h));
    x.delay.assign(n_delay, ss.converter_i[c]);
    if (ss.converter_lvrt[c]) enter_lvrt(x.logic, 0.0);
    const double k = cp.s_mva / s.base.s_base_mva;
    const Complex i_sys = k * Complex(x.id, x.iq) * unit_phasor(x.delta);
    x.p_in = (ss.v_port[ports.converter_port(c)] * std::conj(i_sys)).real() / k;
    if (!cp.emt_ideal_current_source) {
      for (int ph = 0; ph < 3; ++ph) x.source[ph] = conv_source[c][ph];
      // Steady state: L di/dt = 0, so the PI outputs are R·i (converter base).
      x.x_d = cp.filter_z_pu.real() * x.id;
      x.x_q = cp.filter_z_pu.real() * x.iq;
      x.e_dq = u_pll + cp.filter_z_pu * Complex(x.id, x.iq);
    }
  }
  const std::optional<double> clearing =
      s.faults.empty() ? std::nullopt : std::optional<double>(s.faults.front().clearing_s());

  SimulationResult res;
  res.engine = "emt";
  res.converter = conv.name;
  TimeSeries& ts = res.series;
  ts.columns = simulation_columns(s, conv);
  if (options.waveforms)
    res.waveforms.columns = {"t_s", "v_a_pu", "v_b_pu", "v_c_pu", "i_a_pu", "i_b_pu", "i_c_pu"};
  const double sb = s.base.s_base_mva;

  // One control update from the measured PCC voltage at the circuit's time, over dt; returns the
  // quantities of the output row.
  std::vector<double> row_now, row_prev;
  // The output's U_c, P_c, Q_c: one-cycle moving averages of the PLL-frame quantities, so that
  // the fundamental-frequency ripple of DC offsets after a switching does not count as a peak
  // (what a PSCAD rms or PQ meter with a one-cycle window shows).
  struct Window {
    std::deque<std::pair<double, double>> samples;  // (dt, value)
    double sum = 0.0, span = 0.0;
    double add(double dt, double v, double period) {
      samples.emplace_back(dt, v);
      sum += dt * v;
      span += dt;
      while (span - samples.front().first >= period - 1e-12 && samples.size() > 1) {
        sum -= samples.front().first * samples.front().second;
        span -= samples.front().first;
        samples.pop_front();
      }
      return span > 0.0 ? sum / span : v;
    }
  } win_u, win_p, win_q;
  const double period = 1.0 / s.base.f_hz;
  auto pcc_voltage = [&](std::size_t c, double out[3]) {
    for (int k = 0; k < 3; ++k) out[k] = circuit.voltage(node(s.converters[c].bus, k));
  };
  auto control = [&](double dt) {
    const double t = circuit.t();
    for (std::size_t m = 0; m < s.motors.size(); ++m) {
      const auto& mp = s.motors[m];
      MotorState& x = ms[m];
      double vabc[3];
      for (int ph = 0; ph < 3; ++ph) vabc[ph] = circuit.voltage(node(mp.bus, ph));
      const Complex vs = park(vabc, 0.0);  // the stationary-frame space vector
      // dψ_s/dt = v_s − R_s·i_s; dψ_r/dt = −R_r·i_r + j·ω_r·ψ_r; 2H·ds/dt = T_m − T_e with
      // T_e = ω0·Im(conj(ψ_s)·i_s) (the air-gap power) and ω_r = ω0·(1 − s). RK4 over dt.
      auto f = [&](const MotorState& y, Complex& dps, Complex& dpr, double& ds) {
        Complex is, ir;
        motor_currents(y, is, ir);
        dps = vs - mp.z_s_pu.real() * is;
        dpr = -mp.r_r_pu * ir + Complex(0.0, w0 * (1.0 - y.slip)) * y.psi_r;
        const double te = w0 * std::imag(std::conj(y.psi_s) * is);
        double net_torque = motor_mechanical_torque_pu(mp, y.t0, y.slip) - te;
        if (y.slip >= 1.0) net_torque = std::min(net_torque, 0.0);  // a stalled rotor is held
        ds = net_torque / (2.0 * mp.h_s);
      };
      if (dt > 0.0) {
        MotorState k = x;
        Complex a1, b1, a2, b2, a3, b3, a4, b4;
        double c1, c2, c3, c4;
        f(x, a1, b1, c1);
        k = x;
        k.psi_s += 0.5 * dt * a1;
        k.psi_r += 0.5 * dt * b1;
        k.slip += 0.5 * dt * c1;
        f(k, a2, b2, c2);
        k = x;
        k.psi_s += 0.5 * dt * a2;
        k.psi_r += 0.5 * dt * b2;
        k.slip += 0.5 * dt * c2;
        f(k, a3, b3, c3);
        k = x;
        k.psi_s += dt * a3;
        k.psi_r += dt * b3;
        k.slip += dt * c3;
        f(k, a4, b4, c4);
        x.psi_s += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        x.psi_r += dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        x.slip += dt / 6.0 * (c1 + 2.0 * c2 + 2.0 * c3 + c4);
      }
    }
    for (std::size_t c = 0; c < s.converters.size(); ++c) {
      const auto& cp = s.converters[c];
      ConverterState& x = cs[c];
      double vabc[3];
      pcc_voltage(c, vabc);
      const Complex u = park(vabc, w0 * t + x.delta);
      const double omega = cp.pll.kp * u.imag() + x.xi;
      const ConverterDynamics& d = cp.dynamics;
      // Measurement lags (exact first-order update over dt).
      const double am = d.measurement_tau_s > 0.0 ? 1.0 - std::exp(-dt / d.measurement_tau_s) : 1.0;
      x.ud_m += am * (u.real() - x.ud_m);
      x.uq_m += am * (u.imag() - x.uq_m);
      const double u_meas = std::hypot(x.ud_m, x.uq_m), th_meas = std::atan2(x.uq_m, x.ud_m);
      update_lvrt_logic(x.logic, cp.lvrt, t, u_meas, th_meas, clearing);
      const double id_ref = gfl_d_reference(cp, x.udc, x.xdc);
      DqCurrent cmd = gfl_current_command(cp, u_meas, th_meas, x.logic.mode, id_ref);
      if (!x.delay.empty()) {
        x.delay.push_back(cmd);
        cmd = x.delay.front();
        x.delay.pop_front();
      }
      const double k = cp.s_mva / sb;
      double p_c;
      if (cp.emt_ideal_current_source) {
        const double ai = d.current_tau_s > 0.0 ? 1.0 - std::exp(-dt / d.current_tau_s) : 1.0;
        x.id += ai * (cmd.d - x.id);
        x.iq += ai * (cmd.q - x.iq);
        p_c = u.real() * x.id + u.imag() * x.iq;  // converter pu, eq. (5)
      } else {
        // Measured filter current (converter base) in the PLL frame.
        double iabc[3];
        for (int ph = 0; ph < 3; ++ph) iabc[ph] = circuit.current(x.source[ph]) / k;
        const Complex i = park(iabc, w0 * t + x.delta);
        x.id = i.real();
        x.iq = i.imag();
        // dq current PIs with feed-forward of U_c and cross-decoupling, tuned by internal-model
        // control so that the closed loop is the first-order lag T_i of the RMS engine:
        // K_p = L/T_i, K_i = R/T_i (L = X_f/ω0).
        const double l = cp.filter_z_pu.imag() / w0, r = cp.filter_z_pu.real();
        const double ti = std::max(d.current_tau_s, 20.0 * h);
        const double kp = l / ti, ki = r / ti;
        const double wl = (w0 + omega) * l;
        const Complex err{cmd.d - x.id, cmd.q - x.iq};
        Complex e{u.real() + kp * err.real() + x.x_d - wl * x.iq,
                  u.imag() + kp * err.imag() + x.x_q + wl * x.id};
        // The modulation limit comes from the DC-link voltage; without a DC model the DC source
        // is ideal and the converter voltage unlimited, as in the RMS engine.
        const bool saturated = cp.dc_link.enabled && std::abs(e) > cp.modulation_max_pu * x.udc;
        const double e_max = cp.modulation_max_pu * x.udc;
        if (saturated)
          e *= e_max / std::abs(e);  // modulation limit; the integrators hold
        else {
          x.x_d += dt * ki * err.real();
          x.x_q += dt * ki * err.imag();
        }
        x.e_dq = e;
        p_c = e.real() * x.id + e.imag() * x.iq;  // at the converter terminal (lossless)
      }
      if (cp.dc_link.enabled) {
        const double hdc = cp.dc_link.energy_time_s(cp.s_mva);
        x.udc += dt * (x.p_in - p_c - dc_chopper_power(cp.dc_link, x.udc)) / (2.0 * hdc * x.udc);
        x.xdc += dt * dc_pi_integrator_rate(cp, x.udc, x.xdc, x.logic.mode.lvrt_active);
      }
      // PLL, eq. (1), forward Euler at the EMT step.
      x.delta += dt * omega;
      x.xi += dt * cp.pll.ki * u.imag();
      if (c == sel) {
        const double p = k * p_c, q = k * (u.imag() * x.id - u.real() * x.iq);
        const double u_avg = win_u.add(dt, std::abs(u), period);
        const double p_avg = win_p.add(dt, p, period), q_avg = win_q.add(dt, q, period);
        row_now = {t,
                   rad_to_deg(x.delta),
                   omega,
                   rad_to_deg(std::atan2(u.imag(), u.real())),
                   u_avg,
                   p_avg * sb,
                   q_avg * sb,
                   x.id,
                   x.iq,
                   x.logic.mode.lvrt_active ? 1.0 : 0.0,
                   x.logic.mode.decoupled_active ? 1.0 : 0.0};
        if (cp.dc_link.enabled) row_now.push_back(x.udc);
        for (const auto& mx : ms) {
          row_now.push_back(mx.slip);
          row_now.push_back(1.0 - mx.slip);
        }
        if (options.waveforms) {
          std::vector<double> w{t, vabc[0], vabc[1], vabc[2]};
          for (int kk = 0; kk < 3; ++kk)
            w.push_back(k * std::real(Complex(x.id, x.iq) *
                                      unit_phasor(w0 * t + x.delta - kk * kTwoPiThird)));
          res.waveforms.rows.push_back(std::move(w));
        }
      }
    }
  };
  // The converter currents for the step to t_next, from the control state.
  auto inject = [&](double t_next) {
    for (const GridSource& g : grid_sources) {
      double e_abc[3];
      phase_values(g.u, w0 * t_next, e_abc);
      for (int k = 0; k < 3; ++k) circuit.set_source_voltage(g.el[k], e_abc[k]);
    }
    for (std::size_t m = 0; m < s.motors.size(); ++m) {
      const auto& mp = s.motors[m];
      Complex is, ir;
      motor_currents(ms[m], is, ir);
      // The states are at the circuit's time; the space vector turns at ω0 until t_next.
      double i_abc[3];
      phase_values(is, w0 * (t_next - circuit.t()), i_abc);
      const double km = mp.s_mva / sb;
      for (int ph = 0; ph < 3; ++ph)
        circuit.add_injection(node(mp.bus, ph),
                              -km * i_abc[ph] + circuit.voltage(node(mp.bus, ph)) / kDampingR);
    }
    for (std::size_t c = 0; c < s.converters.size(); ++c) {
      const auto& cp = s.converters[c];
      const ConverterState& x = cs[c];
      const double k = cp.s_mva / sb;
      if (!cp.emt_ideal_current_source) {
        double e_abc[3];
        phase_values(x.e_dq, w0 * t_next + x.delta, e_abc);
        for (int ph = 0; ph < 3; ++ph) circuit.set_source_voltage(x.source[ph], e_abc[ph]);
        continue;
      }
      double i_abc[3];
      phase_values(Complex(x.id, x.iq), w0 * t_next + x.delta, i_abc);
      for (int kk = 0; kk < 3; ++kk)
        circuit.add_injection(node(cp.bus, kk),
                              k * i_abc[kk] + circuit.voltage(node(cp.bus, kk)) / kDampingR);
    }
  };

  // Switching instants, in order.
  struct Switching {
    double t;
    std::size_t fault;
    bool close;
  };
  std::vector<Switching> sw;
  for (std::size_t f = 0; f < s.faults.size(); ++f) {
    sw.push_back({s.faults[f].start_s, f, true});
    if (s.faults[f].clearing_s() < sim.t_end_s) sw.push_back({s.faults[f].clearing_s(), f, false});
  }
  std::stable_sort(sw.begin(), sw.end(), [](const auto& a, const auto& b) { return a.t < b.t; });

  long steps = 0;
  std::optional<double> stopped_at;
  std::size_t next_sw = 0;
  long k_out = 0;
  const double eps = 1e-12;
  auto emit = [&] {
    // Output rows at the multiples of output_step_s passed by this step, interpolated linearly.
    while (true) {
      const double t_out = static_cast<double>(k_out) * sim.output_step_s;
      if (t_out > row_now[0] + eps || t_out > sim.t_end_s + eps) break;
      std::vector<double> r = row_now;
      if (!row_prev.empty() && row_now[0] > row_prev[0]) {
        const double a = (t_out - row_prev[0]) / (row_now[0] - row_prev[0]);
        for (std::size_t i = 0; i < r.size(); ++i)
          r[i] = row_prev[i] + a * (row_now[i] - row_prev[i]);
        r[9] = row_now[9];  // mode flags are not interpolated
        r[10] = row_now[10];
      }
      r[0] = t_out;
      ts.rows.push_back(std::move(r));
      ++k_out;
      if (options.stop_when && !stopped_at && options.stop_when(ts.rows.back())) stopped_at = t_out;
    }
    row_prev = row_now;
  };
  control(0.0);
  emit();
  while (circuit.t() < sim.t_end_s - eps && !stopped_at) {
    double dt = std::min(h, sim.t_end_s - circuit.t());
    const bool at_switching = next_sw < sw.size() && sw[next_sw].t <= circuit.t() + dt + eps;
    if (at_switching) dt = std::max(0.0, sw[next_sw].t - circuit.t());
    if (dt > eps) {
      inject(circuit.t() + dt);
      circuit.step(dt);
      ++steps;
      control(dt);
      emit();
    }
    if (at_switching) {
      while (next_sw < sw.size() && sw[next_sw].t <= circuit.t() + eps) {
        const Switching& e = sw[next_sw++];
        const FaultParams& fp = s.faults[e.fault];
        for (int k = 0; k < 3; ++k) circuit.set_switch(fault_switch[e.fault][k], e.close);
        if (!e.close)
          for (std::size_t b : fp.trip_branches)
            for (int el : breaker_switch[b]) circuit.set_switch(el, false);
        res.events.push_back(
            fmt::format("t = {:.6f} s: {}", circuit.t(), fault_event_text(s, fp, e.close)));
      }
      // Critical damping adjustment: two backward-Euler half steps after the switching.
      for (int half = 0; half < 2 && circuit.t() < sim.t_end_s - eps && !stopped_at; ++half) {
        inject(circuit.t() + h / 2);
        circuit.step(h / 2, Integration::kBackwardEuler);
        ++steps;
        control(h / 2);
        emit();
      }
    }
  }
  res.steps = steps;
  MetricContext mc;
  if (!s.faults.empty()) {
    mc.fault_start_s = s.faults.front().start_s;
    mc.clearing_s = s.faults.front().clearing_s();
  }
  mc.delta0_deg = rad_to_deg(ss.converter_delta[sel]);
  mc.meter_window_s = period;
  res.summary = compute_metrics(ts, mc);
  res.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  res.summary["engine"] = "emt";
  if (stopped_at) res.summary["stopped_early_s"] = *stopped_at;
  res.summary["emt_fundamental"] =
      "u_pu, p_mw, q_mvar: one-cycle moving averages of the PLL-frame dq quantities; the other "
      "columns: instantaneous PLL-frame values";
  res.summary["steps"] = res.steps;
  res.summary["wall_time_s"] = res.wall_time_s;
  return res;
}

}  // namespace ibrsim
