// EMT nodal solver (Dommel): every element a trapezoidal companion model, a conductance G and a
// history current source; the conductance matrix is factorised once per topology (switch state
// and step) with SuiteSparse KLU and cached. Nodes are 0..n−1; −1 is ground. Quantities are
// instantaneous, per unit of the peak phase base (a phasor of rms magnitude 1 pu is a sinusoid
// of amplitude 1 pu), conductances in pu.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <vector>

#include <Eigen/Sparse>

namespace ibrsim {

enum class Integration { kTrapezoidal, kBackwardEuler };

class EmtCircuit {
 public:
  explicit EmtCircuit(int nodes);
  ~EmtCircuit();
  EmtCircuit(const EmtCircuit&) = delete;
  EmtCircuit& operator=(const EmtCircuit&) = delete;

  int nodes() const { return n_; }
  // Elements; each returns its index. R in pu, L and C in pu·s (X/ω0 and B/ω0).
  // `ratio` t > 0 puts an ideal transformer t:1 between node a and the element (an off-nominal
  // tap at the from end): the element sees v_a/t − v_b, its current i flows on the secondary,
  // node a draws i/t, and the companion i = g·(v_a/t − v_b) + hist stamps the conductance block
  // [g/t², −g/t; −g/t, g] with −hist/t injected at a and +hist at b (exact for either rule).
  int add_resistor(int a, int b, double r, double ratio = 1.0);
  int add_series_rl(int a, int b, double r, double l, double ratio = 1.0);  // l > 0
  int add_series_rc(int a, int b, double r, double c, double ratio = 1.0);  // c > 0
  int add_capacitor(int a, int b, double c);
  // Makes an R, R-L or R-C element's a side a combination of node voltages, an ideal
  // transformer with several primary windings: the element sees Σ_m c_m·v(n_m) − v_b and node
  // n_m draws c_m·i, so that the element stamps g·c_m·c_j between n_m and n_j, −g·c_m between
  // n_m and b, and −c_m·hist at n_m (the ratio's case is the one node a with c = 1/t). A
  // three-phase phase shifter is three such elements, row k of T(θ)/t each (three_phase.h); a
  // transformer's winding unit one with its windings' nodes (emt_network.cc). A node −1
  // (ground) adds nothing. Call before the first step.
  void set_primary(int element, const std::array<int, 3>& nodes, const std::array<double, 3>& c);
  // An ideal voltage e(t) behind a series R-L from ground to node a (e on the ground side).
  int add_source(int a, double r, double l, std::function<double(double)> e);
  // A voltage source set by a controller, behind a series R-L from ground to node a: the
  // voltage for the coming step is set with set_source_voltage() before each step.
  int add_controlled_source(int a, double r, double l, double e0);
  void set_source_voltage(int element, double e_next) { hot_[element].e_next = e_next; }
  // A resistor that exists only while closed.
  int add_switch(int a, int b, double r_on, bool closed);

  // A three-phase coupled R-L (a line or a source with its zero-sequence impedance, SPEC.md §2b):
  // phase k from node a[k] to b[k] (−1: ground) with u = R·i + L·di/dt, R and L symmetric 3×3
  // (self and mutual terms) and R + L·2/h regular. Companion (trapezoidal): i_n = G·u_n +
  // G·(u_{n−1}
  // + (2L/h − R)·i_{n−1}), G = (R + 2L/h)⁻¹; backward Euler: i_n = G·u_n + G·(L/h)·i_{n−1},
  // G = (R + L/h)⁻¹. Its own index space (coupled_current): it is not an element.
  using Matrix3 = std::array<std::array<double, 3>, 3>;
  int add_coupled_rl(const std::array<int, 3>& a, const std::array<int, 3>& b, const Matrix3& r,
                     const Matrix3& l);
  // The same from ground to node[k] with a voltage e_k in series on the ground side (a source
  // behind a coupled impedance), set for the coming step by set_coupled_source_voltages; the
  // current flows into node[k].
  int add_coupled_source(const std::array<int, 3>& node, const Matrix3& r, const Matrix3& l,
                         const std::array<double, 3>& e0);
  void set_coupled_source_voltages(int group, const std::array<double, 3>& e_next);
  double coupled_current(int group, int phase) const { return coupled_[group].i[phase]; }
  void set_coupled_initial_currents(int group, const std::array<double, 3>& i);
  int num_coupled() const { return static_cast<int>(coupled_.size()); }

  void set_switch(int element, bool closed);
  bool switch_closed(int element) const;
  // Current injected into a node this step (controlled current sources); cleared by step().
  void add_injection(int node, double i) { injection_[node] += i; }

  // The state at t0: the current of every element that carries one (from a to b; the others
  // start at zero), then the node voltages.
  int num_elements() const { return static_cast<int>(el_.size()); }
  void set_initial_current(int element, double i);
  void initialize(double t0, const std::vector<double>& v);

  // Advances to t + h with the given integration rule (backward Euler damps the numerical
  // oscillation after a switching, see docs/MODEL.md). Throws NumericalError when the
  // conductance matrix of the present topology is singular.
  void step(double h, Integration rule = Integration::kTrapezoidal);
  // The same, the time after the step given by the caller: a fixed-step engine's grid instant
  // k·h, free of the rounding that repeated additions t + h accumulate over millions of steps.
  // t_next − t() is h up to that rounding (or the step itself, off the grid).
  void step_to(double t_next, double h, Integration rule = Integration::kTrapezoidal);

  double t() const { return t_; }
  double voltage(int node) const { return node < 0 ? 0.0 : v_[static_cast<std::size_t>(node)]; }
  // From a to b (on the secondary of an element with a tap ratio).
  double current(int element) const { return hot_[element].i; }
  // Instantaneous power absorbed by an element (v_a/t − v_b)·i (t = 1 without a tap ratio).
  double power(int element) const;
  // Number of distinct factorisations made so far (topology × step × rule; steps that differ in
  // any bit are distinct: a step of 0.3 ps is not one of 0.1 ps).
  int factorisations() const { return static_cast<int>(lu_.size()); }

 private:
  enum class Kind { kR, kRL, kRC, kC, kSource, kControlled, kSwitch };
  // What the factorisation needs of an element (and its source's function).
  struct Element {
    Kind kind;
    int a, b;
    double r, l, c;
    std::function<double(double)> e;
    bool closed = true;
    double ratio = 1.0;    // ideal transformer ratio:1 at node a (R, RL, RC)
    bool coupled = false;  // set_primary: the a side is Σ pc·v(pn)
    std::array<int, 3> pn{};
    std::array<double, 3> pc{};
  };
  // What a step reads and writes of it, compact (64 bytes, not the 160 of Element: case118's
  // 2 000 elements are streamed twice a step). Ground is node n_ here, whose voltage v_[n_] is 0,
  // so that reading a voltage does not test for it.
  struct Hot {
    Kind kind;
    int a, b;
    bool coupled = false;
    bool no_l = false;  // a source without inductance
    double ratio = 1.0;
    double i = 0.0;                     // current a -> b at the last step
    double vc = 0.0;                    // RC: capacitor voltage
    double e_prev = 0.0, e_next = 0.0;  // a source's voltage at t and at t + h
    double c = 0.0;                     // RC: C
  };
  // The voltage across the element itself: v_a/ratio − v_b, or Σ_m c_m·v(n_m) − v_b.
  // (A division by a ratio of 1 is skipped: it is exact, and most elements have none.)
  [[gnu::always_inline]] double element_voltage(std::size_t k) const {
    const Hot& e = hot_[k];
    const double* v = v_.data();
    if (!e.coupled) return (e.ratio == 1.0 ? v[e.a] : v[e.a] / e.ratio) - v[e.b];
    const Element& c = el_[k];
    double u = -v[e.b];
    for (int m = 0; m < 3; ++m) u += c.pc[m] * voltage(c.pn[m]);
    return u;
  }
  int push(Element el);
  int add_with_ratio(Element el, double ratio);
  // The companion i_n = g·v_ab,n + hist: g and hist's coefficient c for a step and rule.
  struct Coefficients {
    double g, c;
  };
  Coefficients coefficients(const Element& el, double h, Integration rule) const;
  struct Coupled {
    std::array<int, 3> a, b;  // −1: ground
    Matrix3 r, l;
    bool source = false;
    std::array<double, 3> i{}, e_prev{}, e_next{};
    std::array<double, 3> hist{};  // this step's G·e_next + history
  };
  // G and G·C (C = 2L/h − R, or L/h) of a coupled element for a step and rule.
  struct CoupledCoefficients {
    Matrix3 g, gc;
  };
  CoupledCoefficients coupled_coefficients(const Coupled& c, double h, Integration rule) const;
  // Its branch voltage v_a − v_b (without the source).
  double coupled_voltage(const Coupled& c, int k) const {
    return v_[c.a[k] < 0 ? n_ : c.a[k]] - v_[c.b[k] < 0 ? n_ : c.b[k]];
  }
  void coupled_history(const CoupledCoefficients& co, Coupled& c, bool trap);
  std::vector<Coupled> coupled_;
  struct Factor;
  const Factor& factor(double h, Integration rule);

  int n_;
  double t_ = 0.0;
  std::vector<Element> el_;
  std::vector<Hot> hot_;  // el_'s, index by index
  // The elements grouped by kind (in order within a kind), for the per-element passes of a
  // step: the kind's branch is then the same from one element to the next.
  std::vector<int> by_kind_;
  std::array<std::size_t, 8> kind_start_{};  // by_kind_[kind_start_[k], kind_start_[k + 1]): kind k
  std::vector<int> sources_;                 // the fixed sources (e(t) per step)
  std::size_t grouped_ = 0;                  // elements when by_kind_ was built
  void group();
  // Where each element's history goes in the right-hand side, in the elements' order (16 bytes
  // each): a (or kNone: a source's or ground; kCoupled: its primary), b (−1: ground), the ratio.
  static constexpr int kNone = -1, kCoupled = -2;
  struct Scatter {
    int a, b;
    double ratio;
  };
  std::vector<Scatter> scatter_;
  std::vector<double> v_, injection_;  // v_: n_ + 1 entries, the last ground's 0
  std::map<std::tuple<std::vector<bool>, std::uint64_t, int>, std::unique_ptr<Factor>> lu_;
  // The factorisation of the last step, reused while the switches, the step and the rule stay.
  const Factor* last_ = nullptr;
  double last_h_ = 0.0;
  Integration last_rule_ = Integration::kTrapezoidal;
  // Per-step scratch, sized once.
  Eigen::VectorXd rhs_, solution_;
  std::vector<double> hist_;
};

}  // namespace ibrsim
