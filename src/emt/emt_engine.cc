#include "emt/emt_engine.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <new>
#include <optional>
#include <tuple>

#include <fmt/format.h>

#include "core/error.h"
#include "network/emt_circuit.h"
#include "network/thevenin.h"
#include "network/three_phase.h"
#include "sim/outputs.h"
#include "sim/power_flow_init.h"
#include "sim/steady_state.h"

namespace ibrsim {

namespace {

constexpr double kSmallR = kIdealSourceR_pu;  // an ideal source or a bolted switch

// The network's part of the three-phase circuit: branches (with breakers where protection can
// trip them), shunts, sources, faults. Devices attach themselves to it (Device::emt_attach).
struct EmtNetwork {
  int nodes = 0;
  std::vector<double> v_init;                  // initial node voltages
  std::vector<std::vector<int>> fault_switch;  // per fault: one switch per leg (fault_legs)
  // Per fault and phase, the switch whose current (a -> b) is that phase's current into the
  // fault, and its sign (−1 for a line-to-line fault's second phase); −1: the phase is not
  // faulted.
  std::vector<std::array<int, 3>> phase_switch;
  std::vector<std::array<double, 3>> phase_sign;
  std::vector<std::vector<int>> breaker_switch;  // per branch: 6 switches (both ends) or none
  struct GridSource {
    Complex u;
    int el[3];
    int coupled;          // the coupled R-L group of a source with its own z0, or −1
    RotatingFrame frame;  // e^{jω0·t}
  };
  std::vector<GridSource> grid_sources;
  std::vector<std::string> notes;  // for the summary (default sequence data)
};

int bus_node(std::size_t bus, int phase) {
  return static_cast<int>(3 * bus) + phase;
}

// A three-phase phase shifter's voltage ratio: v_secondary = T·v_primary/t rotates the space
// vector by −θ (the positive sequence by −θ, the negative by +θ) and keeps the zero sequence,
// T_kj = 1/3 + (2/3)·cos((j − k)·2π/3 − θ): a rotation about the zero-sequence axis, so Tᵀ·T = I
// and a set's b/2 on the secondary is b/(2t²) on each primary phase. A balanced set V_primary
// becomes V_primary/τ, τ = t·e^{jθ}: the phasor model's (network.h Branch).
std::array<std::array<double, 3>, 3> phase_shifter_ratio(double tap, double shift_rad) {
  std::array<std::array<double, 3>, 3> a{};
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j)
      a[k][j] = (1.0 / 3.0 + 2.0 / 3.0 * std::cos((j - k) * kTwoPiThird - shift_rad)) / tap;
  return a;
}

// A fault's legs (SPEC.md §2b): each a switch from a bus phase (phase) to its target, in series
// with the leg's impedance. A line-to-line fault is one leg from its first phase to the second
// (2·z: the two phases carry one current); a line-to-ground fault one leg to ground (z + z_g);
// the other types a leg per faulted phase, to ground when z_g = 0 (the three-phase fault as the
// engine has always stamped it), else to a fault point that z_g grounds.
struct FaultLeg {
  int phase;  // 0, 1, 2: a, b, c
  int to;     // -1: ground; 0..2: that phase of the bus (line to line); 3: the fault point
  Complex z;
};
std::vector<FaultLeg> fault_legs(const FaultParams& f) {
  const auto ph = f.phases();
  std::vector<int> p;
  for (int k = 0; k < 3; ++k)
    if (ph[k]) p.push_back(k);
  // "ca" is c and a: its current leaves phase c (the first letter) into phase a.
  if (f.type == FaultType::kCa) std::swap(p[0], p[1]);
  if (!f.grounded()) return {{p[0], p[1], 2.0 * f.z_pu}};
  if (p.size() == 1) return {{p[0], -1, f.z_pu + f.z_ground_pu}};
  const bool point = std::abs(f.z_ground_pu) > 0.0;
  std::vector<FaultLeg> legs;
  for (int k : p) legs.push_back({k, point ? 3 : -1, f.z_pu});
  return legs;
}
// Whether a fault's point is a node of its own (several grounded legs through z_g).
bool has_fault_point(const FaultParams& f) {
  const auto ph = f.phases();
  return f.grounded() && std::count(ph.begin(), ph.end(), true) > 1 &&
         std::abs(f.z_ground_pu) > 0.0;
}
// The nodes a fault adds: one between the switch and the R-L of each reactive leg, and its point.
int fault_nodes(const FaultParams& f) {
  int n = has_fault_point(f) ? 1 : 0;
  for (const FaultLeg& leg : fault_legs(f))
    if (std::fabs(leg.z.imag()) > 0.0) ++n;
  return n;
}

// Faults: a switch per leg (on-resistance R, or a small one with a series R-L for X), and the
// fault point's z_g to ground. The extra nodes follow the buses' in the faults' order.
void add_faults(const Scenario& s, double w0, EmtCircuit& circuit, EmtNetwork& en) {
  int extra = static_cast<int>(3 * s.network.buses.size());
  for (const auto& f : s.faults) {
    const std::vector<FaultLeg> legs = fault_legs(f);
    int reactive = 0;
    for (const FaultLeg& leg : legs) reactive += std::fabs(leg.z.imag()) > 0.0 ? 1 : 0;
    const int point = has_fault_point(f) ? extra + reactive : -1;
    std::vector<int> sw;
    std::array<int, 3> phase_sw{-1, -1, -1};
    std::array<double, 3> sign{1.0, 1.0, 1.0};
    int next = extra;
    std::vector<std::tuple<int, int, Complex>> rl;  // the reactive legs' R-L, after the switches
    for (const FaultLeg& leg : legs) {
      const int a = bus_node(f.bus, leg.phase);
      const int to = leg.to < 0 ? -1 : leg.to == 3 ? point : bus_node(f.bus, leg.to);
      phase_sw[leg.phase] = static_cast<int>(sw.size());
      if (leg.to >= 0 && leg.to < 3) {
        phase_sw[leg.to] = static_cast<int>(sw.size());
        sign[leg.to] = -1.0;
      }
      if (std::fabs(leg.z.imag()) > 0.0) {
        sw.push_back(circuit.add_switch(a, next, kSmallR, false));
        rl.emplace_back(next++, to, leg.z);
      } else {
        sw.push_back(circuit.add_switch(a, to, std::max(leg.z.real(), kSmallR), false));
      }
    }
    for (const auto& [from, to, z] : rl) circuit.add_series_rl(from, to, z.real(), z.imag() / w0);
    if (point >= 0) {
      const Complex zg = f.z_ground_pu;
      if (zg.imag() > 0.0)
        circuit.add_series_rl(point, -1, zg.real(), zg.imag() / w0);
      else
        circuit.add_resistor(point, -1, std::max(zg.real(), kSmallR));
    }
    extra += fault_nodes(f);
    for (int& k : phase_sw)
      if (k >= 0) k = sw[k];
    en.fault_switch.push_back(sw);
    en.phase_switch.push_back(phase_sw);
    en.phase_sign.push_back(sign);
  }
}

// The phase-domain matrices of a symmetric three-phase element from its sequence impedances
// (SPEC.md §2b): self (z0 + 2·z1)/3, mutual (z0 − z1)/3; R in pu, L = X/ω0.
struct CoupledRl {
  EmtCircuit::Matrix3 r, l;
};
CoupledRl coupled_rl(Complex z1, Complex z0, double w0) {
  const Complex self = (z0 + 2.0 * z1) / 3.0, mutual = (z0 - z1) / 3.0;
  CoupledRl c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const Complex z = i == j ? self : mutual;
      c.r[i][j] = z.real();
      c.l[i][j] = z.imag() / w0;
    }
  return c;
}

// A branch's zero-sequence data as the EMT engine stamps it: (z0, b0), or nullopt for the
// uncoupled phases of today (z0 = z, b0 = b). A line (no tap, no shift) takes 3·z and 0.6·b by
// default; its phases are coupled in a scenario with an unbalanced fault, or when z0 or b0 is
// given. In a scenario of balanced faults nothing excites the zero sequence but the interruption
// at current zeros (a few ms), and without data the phases stay uncoupled, as they always were.
struct ZeroSequence {
  Complex z0;
  double b0;
};
std::optional<ZeroSequence> branch_zero_sequence(const Scenario& s, const Branch& br,
                                                 bool unbalanced,
                                                 std::vector<std::string>& defaulted) {
  const bool given = br.z0_pu || br.b0_pu;
  const std::string key = "branch." + br.name + (br.z0_pu ? ".z0_pu" : ".b0_pu");
  if (has_tap(br)) {
    // A transformer: its windings (YNd, ...) are not modelled yet; without them z0 = z.
    if (given)
      throw InputError(s.where(key), key,
                       "zero-sequence data on a branch with a tap or a phase shift (a "
                       "transformer) is not represented by the EMT engine yet (its windings, "
                       "issue #26): leave z0_pu and b0_pu out (z0 = z)");
    return std::nullopt;
  }
  if (!unbalanced && !given) return std::nullopt;
  if (br.z_pu.imag() < 0.0) {
    if (given)
      throw InputError(s.where(key), key,
                       "a series-capacitive branch (negative reactance) has no coupled "
                       "three-phase model in the EMT engine: leave z0_pu and b0_pu out");
    return std::nullopt;
  }
  if (!br.z0_pu || !br.b0_pu) defaulted.push_back(br.name);
  const ZeroSequence zs{br.z0_pu.value_or(3.0 * br.z_pu),
                        br.b0_pu.value_or(br.b_pu >= 0.0 ? 0.6 * br.b_pu : br.b_pu)};
  if (br.b_pu < 0.0 && zs.b0 != br.b_pu)
    throw InputError(s.where(key), key, "an inductive charging (b_pu < 0) takes no b0_pu");
  if (zs.b0 > br.b_pu)
    throw InputError(s.where("branch." + br.name + ".b0_pu"), "branch." + br.name + ".b0_pu",
                     fmt::format("expected at most b_pu = {} (a zero-sequence charging above the "
                                 "positive-sequence one would need a negative capacitance "
                                 "between the phases), got {}",
                                 br.b_pu, zs.b0));
  if (zs.z0 == br.z_pu && zs.b0 == br.b_pu) return std::nullopt;
  return zs;
}

// Builds the network's elements into `circuit` (sized by network_nodes) and sets their initial
// currents from the phasor solution v0: the branches (with breakers where protection can trip
// them), the shunts, the sources, the faults.
class NetworkBuilder {
 public:
  NetworkBuilder(const Scenario& s, const Eigen::VectorXcd& v0, double w0, EmtCircuit& circuit)
      : s_(s), net_(s.network), v0_(v0), w0_(w0), circuit_(circuit) {
    for (const auto& f : s.faults) unbalanced_ = unbalanced_ || !f.balanced();
  }
  EmtNetwork build();

 private:
  Complex vbus(std::size_t b) const { return v0_(static_cast<Eigen::Index>(b)); }
  // An element set's initial phasor current (a -> b).
  void init(const int el[3], Complex i0) {
    for (int k = 0; k < 3; ++k) circuit_.set_initial_current(el[k], phase_value(i0, 0.0, k));
  }
  // Series R-L (X > 0), R-C (X < 0) or R (X = 0), one per phase; b_base < 0: to ground. With
  // a tap ratio t, seen through an ideal t:1 transformer at a (i0: the secondary's current).
  std::array<int, 3> add_impedance(int a_base, int b_base, Complex z, Complex i0,
                                   double ratio = 1.0);
  void add_branches();
  void add_branch(std::size_t bi, const std::vector<bool>& breakered, int& next_node);
  // A line's charging b/2 at one end (scale: 1/t² at a tapped from end), with its zero-sequence
  // b0/2 when coupled (b0 not null): C0 = b0/2 from each phase to ground and (b − b0)/6 between
  // the phases.
  void add_charging(int node, std::size_t bus, double b, const double* b0, double scale);
  void add_sources();
  void check_passive() const;

  const Scenario& s_;
  const Network& net_;
  const Eigen::VectorXcd& v0_;
  const double w0_;
  EmtCircuit& circuit_;
  EmtNetwork en_;
  bool unbalanced_ = false;
  std::vector<std::string> defaulted_;  // lines on the default zero-sequence data
};

std::array<int, 3> NetworkBuilder::add_impedance(int a_base, int b_base, Complex z, Complex i0,
                                                 double ratio) {
  std::array<int, 3> el{};
  for (int k = 0; k < 3; ++k) {
    const int a = a_base + k, b = b_base < 0 ? -1 : b_base + k;
    if (z.imag() > 0.0)
      el[k] = circuit_.add_series_rl(a, b, z.real(), z.imag() / w0_, ratio);
    else if (z.imag() < 0.0)
      el[k] = circuit_.add_series_rc(a, b, z.real(), -1.0 / (w0_ * z.imag()), ratio);
    else
      el[k] = circuit_.add_resistor(a, b, std::max(z.real(), kSmallR), ratio);
  }
  init(el.data(), i0);
  return el;
}

// A negative resistance (a MATPOWER load with negative P, e.g. eight buses of case300, becomes
// one at its solved voltage) has no passive three-phase element; the phasor engine takes it.
void NetworkBuilder::check_passive() const {
  for (const auto& sh : net_.shunts)
    if (sh.z_pu.real() < 0.0)
      throw InputError(s_.where(s_.power_system ? "network.matpower" : "load"), sh.name,
                       fmt::format("'{}' at bus '{}' has a negative resistance ({:.4g} pu: it "
                                   "delivers active power), which the EMT engine does not "
                                   "represent; use the RMS engine",
                                   sh.name, net_.buses[sh.bus].name, sh.z_pu.real()));
  for (const auto& br : net_.branches)
    if (br.z_pu.real() < 0.0)
      throw InputError(s_.where(s_.power_system ? "network.matpower" : "branch"), br.name,
                       fmt::format("branch '{}' has a negative resistance ({:.4g} pu), which the "
                                   "EMT engine does not represent; use the RMS engine",
                                   br.name, br.z_pu.real()));
}

EmtNetwork NetworkBuilder::build() {
  check_passive();
  en_.v_init.assign(circuit_.nodes(), 0.0);
  for (std::size_t b = 0; b < net_.buses.size(); ++b)
    for (int k = 0; k < 3; ++k) en_.v_init[bus_node(b, k)] = phase_value(vbus(b), 0.0, k);
  add_branches();
  for (const auto& sh : net_.shunts)
    add_impedance(bus_node(sh.bus, 0), -1, sh.z_pu, vbus(sh.bus) / sh.z_pu);
  add_sources();
  add_faults(s_, w0_, circuit_, en_);
  if (!defaulted_.empty()) {
    std::string names;
    for (std::size_t k = 0; k < defaulted_.size() && k < 10; ++k)
      names += (k ? ", " : "") + defaulted_[k];
    if (defaulted_.size() > 10) names += fmt::format(" and {} more", defaulted_.size() - 10);
    en_.notes.push_back(
        fmt::format("{} line(s) without zero-sequence data take the defaults z0 = 3·z, b0 = 0.6·b "
                    "(docs/MODEL.md §16): {}",
                    defaulted_.size(), names));
  }
  return std::move(en_);
}

// Branches that protection can trip get a breaker at both ends: per phase a switch (closed:
// kSmallR) in parallel with its open resistance, so that the opened line keeps a (negligible)
// path to ground and the matrix stays regular.
void NetworkBuilder::add_branches() {
  std::vector<bool> breakered(net_.branches.size(), false);
  for (const auto& f : s_.faults)
    for (std::size_t b : f.trip_branches) breakered[b] = true;
  en_.breaker_switch.resize(net_.branches.size());
  int next_node = static_cast<int>(3 * net_.buses.size());
  for (const auto& f : s_.faults) next_node += fault_nodes(f);
  for (std::size_t bi = 0; bi < net_.branches.size(); ++bi) add_branch(bi, breakered, next_node);
}

void NetworkBuilder::add_branch(std::size_t bi, const std::vector<bool>& breakered,
                                int& next_node) {
  constexpr double kBreakerOpenR = 1e4;  // pu: 5 MΩ on 230 kV / 100 MVA, 1e-4 pu leakage
  const auto& br = net_.branches[bi];
  const std::optional<ZeroSequence> zs = branch_zero_sequence(s_, br, unbalanced_, defaulted_);
  // MATPOWER's model (Branch): the ideal tap τ:1 at the from end, the pi section on its
  // secondary. The series element is stamped through the ratio (a phase shifter: through
  // phase_shifter_ratio, coupling the phases), the secondary's b/2 as a capacitor b/(2t²) on
  // the primary (the same admittance seen through the transformer).
  const double t = br.tap_ratio;
  const Complex tau = std::polar(t, deg_to_rad(br.shift_deg));
  const Complex i0 = (vbus(br.from) / tau - vbus(br.to)) / br.z_pu;  // on the secondary
  const BranchAdmittance y = branch_admittance(br);
  // The currents into the branch at its two ends (through the breakers).
  const Complex i_from = y.ff * vbus(br.from) + y.ft * vbus(br.to);
  const Complex i_to = y.tf * vbus(br.from) + y.tt * vbus(br.to);
  int a = bus_node(br.from, 0), b = bus_node(br.to, 0);
  if (breakered[bi]) {
    for (auto [bus_n, line_n, bus] :
         {std::tuple{a, next_node, br.from}, std::tuple{b, next_node + 3, br.to}}) {
      int sw[3];
      for (int k = 0; k < 3; ++k) {
        sw[k] = circuit_.add_switch(bus_n + k, line_n + k, kSmallR, true);
        en_.breaker_switch[bi].push_back(sw[k]);
        circuit_.add_resistor(bus_n + k, line_n + k, kBreakerOpenR);
        en_.v_init[line_n + k] = phase_value(vbus(bus), 0.0, k);
      }
      init(sw, bus == br.from ? i_from : i_to);
    }
    a = next_node;
    b = next_node + 3;
    next_node += 6;
  }
  if (zs) {
    // A line's phases coupled through its zero-sequence impedance (no tap here).
    const CoupledRl m = coupled_rl(br.z_pu, zs->z0, w0_);
    const int g = circuit_.add_coupled_rl({a, a + 1, a + 2}, {b, b + 1, b + 2}, m.r, m.l);
    circuit_.set_coupled_initial_currents(
        g, {phase_value(i0, 0.0, 0), phase_value(i0, 0.0, 1), phase_value(i0, 0.0, 2)});
  } else {
    const std::array<int, 3> series = add_impedance(a, b, br.z_pu, i0, t);
    if (br.shift_deg != 0.0) {
      const auto ratio = phase_shifter_ratio(t, deg_to_rad(br.shift_deg));
      for (int k = 0; k < 3; ++k) circuit_.set_primary(series[k], {a, a + 1, a + 2}, ratio[k]);
    }
  }
  if (br.b_pu != 0.0) {
    const double* b0 = zs ? &zs->b0 : nullptr;
    add_charging(a, br.from, br.b_pu, b0, 1.0 / (t * t));
    add_charging(b, br.to, br.b_pu, b0, 1.0);
  }
}

void NetworkBuilder::add_charging(int node, std::size_t bus, double b, const double* b0,
                                  double scale) {
  // Line charging: capacitors; a negative charging (some MATPOWER cases carry it, e.g. six
  // branches of case300) is inductive, an inductor X = 1/|B| to ground at each end.
  const double b_end = b / 2.0 * scale;
  if (!b0 || b_end < 0.0) {
    int el[3];
    for (int k = 0; k < 3; ++k)
      el[k] = b_end > 0.0 ? circuit_.add_capacitor(node + k, -1, b_end / w0_)
                          : circuit_.add_series_rl(node + k, -1, 0.0, 1.0 / (w0_ * -b_end));
    init(el, Complex(0.0, b_end) * vbus(bus));
    return;
  }
  const double b0_end = *b0 / 2.0 * scale, bpp = (b_end - b0_end) / 3.0;
  if (b0_end > 0.0) {
    int el[3];
    for (int k = 0; k < 3; ++k) el[k] = circuit_.add_capacitor(node + k, -1, b0_end / w0_);
    init(el, Complex(0.0, b0_end) * vbus(bus));
  }
  if (bpp > 0.0) {
    // Between phase k and phase k + 1: j·b_pp·(V_k − V_k+1), a balanced set.
    int el[3];
    for (int k = 0; k < 3; ++k)
      el[k] = circuit_.add_capacitor(node + k, node + (k + 1) % 3, bpp / w0_);
    init(el, Complex(0.0, bpp) * vbus(bus) * (1.0 - kPhaseShift[1]));
  }
}

// Grid sources: balanced sets set by the engine before each step (one sincos for the three
// phases); a source with a zero-sequence impedance of its own as a coupled R-L.
void NetworkBuilder::add_sources() {
  for (const auto& src : net_.sources) {
    const Complex z = std::abs(src.z_pu) > kZeroImpedancePu ? src.z_pu : Complex(kSmallR, 0.0);
    const std::string key = "source." + src.name;
    if (src.z2_pu && *src.z2_pu != src.z_pu)
      throw InputError(s_.where(key + ".z2_pu"), key + ".z2_pu",
                       "a negative-sequence impedance other than z_pu has no passive three-phase "
                       "model: the EMT engine represents a source by its phases (z2 = z); leave "
                       "z2_pu out or equal to z_pu");
    EmtNetwork::GridSource g{src.u_pu, {0, 0, 0}, -1, {}};
    const Complex i0 = (src.u_pu - vbus(src.bus)) / z;
    std::array<double, 3> e0{}, i0_abc{};
    for (int k = 0; k < 3; ++k) {
      e0[k] = phase_value(src.u_pu, 0.0, k);
      i0_abc[k] = phase_value(i0, 0.0, k);
    }
    if (src.z0_pu && *src.z0_pu != src.z_pu) {
      const CoupledRl m = coupled_rl(z, *src.z0_pu, w0_);
      const std::array<int, 3> n{bus_node(src.bus, 0), bus_node(src.bus, 1), bus_node(src.bus, 2)};
      g.coupled = circuit_.add_coupled_source(n, m.r, m.l, e0);
      circuit_.set_coupled_initial_currents(g.coupled, i0_abc);
    } else {
      for (int k = 0; k < 3; ++k)
        g.el[k] = circuit_.add_controlled_source(bus_node(src.bus, k), std::max(z.real(), 0.0),
                                                 std::max(z.imag(), 0.0) / w0_, e0[k]);
      init(g.el, i0);
    }
    en_.grid_sources.push_back(g);
  }
}

EmtNetwork build_network(const Scenario& s, const Eigen::VectorXcd& v0, double w0,
                         EmtCircuit& circuit) {
  return NetworkBuilder(s, v0, w0, circuit).build();
}

int network_nodes(const Scenario& s) {
  int nodes = static_cast<int>(3 * s.network.buses.size());
  for (const auto& f : s.faults) nodes += fault_nodes(f);
  std::vector<bool> breakered(s.network.branches.size(), false);
  for (const auto& f : s.faults)
    for (std::size_t b : f.trip_branches) breakered[b] = true;
  return nodes + 6 * static_cast<int>(std::count(breakered.begin(), breakered.end(), true));
}

// The network seen from a bus in every topology of the run (pre-fault, each fault applied, after
// each fault's clearing), with the devices open; a topology the reduction refuses is left out.
std::vector<TopologyView> topology_views(const Scenario& s, std::size_t bus) {
  std::vector<TopologyView> out;
  auto add = [&](const Network& net, const std::vector<Shunt>& extra, bool faulted) {
    try {
      out.push_back({thevenin_at(net, bus, extra), faulted});
    } catch (const InputError&) {
    }
  };
  add(s.network, {}, false);
  for (const auto& f : s.faults) {
    // An unbalanced fault's positive-sequence shunt needs the sequence networks (issue #26): its
    // faulted view is the pre-fault network, whose Thevenin impedance bounds the faulted one from
    // above (a shunt only lowers it), with the faulted topology's slope of the converter's law.
    add(s.network, f.balanced() ? std::vector<Shunt>{f.as_shunt()} : std::vector<Shunt>{}, true);
    if (!f.trip_branches.empty()) add(s.network_after(f), {}, false);
  }
  return out;
}

// A step beyond a limit is refused; within a factor two of it, a warning (the measured errors
// at the limits are a degree or two and a few per cent, docs/MODEL.md §7).
void check_step(const Scenario& s, double h, const std::vector<EmtStepLimit>& limits,
                const std::string& what, std::vector<std::string>& warnings) {
  for (const EmtStepLimit& lim : limits) {
    if (h > lim.max_step_s)
      throw InputError(s.where("simulation.step_s"), "simulation.step_s",
                       fmt::format("the EMT step {:.3g} s is too coarse for {}: {}; use at most "
                                   "{:.3g} s",
                                   h, what, lim.reason, lim.max_step_s));
    if (h > 0.5 * lim.max_step_s)
      warnings.push_back(fmt::format(
          "the EMT step {:.3g} s is within a factor two of its limit {:.3g} s for {} ({}): "
          "expect errors of a degree or two",
          h, lim.max_step_s, what, lim.reason));
  }
}

// One-cycle moving averages (what a PSCAD rms or PQ meter with a one-cycle window shows), so
// that the fundamental-frequency ripple of DC offsets after a switching does not count as a peak.
// Every meter takes a sample each step with the same dt, so they share one ring of dt and the
// window's extent; their samples are stored step by step side by side (row k: every meter's
// sample of step k), and a step writes one row and reads the oldest: two sequential streams.
// (One ring per meter read its sample of a cycle ago from 162 places a step in case118, a cache
// miss each, a twelfth of the step.) Grown when a cycle holds more samples (short steps).
// Each meter's sum is added to and subtracted from in the same order as with its own ring.
class Meters {
 public:
  explicit Meters(std::size_t meters) : n_(meters), sum_(meters, 0.0) {}
  // Adds the sample row[cols[m]] of every meter m and writes its average there.
  void add(double dt, std::vector<double>& row, const std::vector<std::size_t>& cols,
           double period) {
    if (n_ == 0) return;
    if (count_ == cap_) grow();
    std::size_t tail = head_ + count_;
    if (tail >= cap_) tail -= cap_;
    dt_[tail] = dt;
    double* slot = &val_[tail * n_];
    for (std::size_t m = 0; m < n_; ++m) {
      const double v = row[cols[m]];
      slot[m] = v;
      sum_[m] += dt * v;
    }
    ++count_;
    span_ += dt;
    while (count_ > 1 && span_ - dt_[head_] >= period - 1e-12) {
      const double d = dt_[head_];
      const double* old = &val_[head_ * n_];
      for (std::size_t m = 0; m < n_; ++m) sum_[m] -= d * old[m];
      span_ -= d;
      if (++head_ == cap_) head_ = 0;
      --count_;
    }
    for (std::size_t m = 0; m < n_; ++m) row[cols[m]] = span_ > 0.0 ? sum_[m] / span_ : slot[m];
  }

 private:
  void grow() {
    const std::size_t cap = std::max<std::size_t>(64, 2 * cap_);
    std::vector<double> dt(cap), val(cap * n_);
    for (std::size_t k = 0; k < count_; ++k) {
      std::size_t from = head_ + k;
      if (from >= cap_) from -= cap_;
      dt[k] = dt_[from];
      std::copy_n(&val_[from * n_], n_, &val[k * n_]);
    }
    dt_ = std::move(dt);
    val_ = std::move(val);
    cap_ = cap;
    head_ = 0;
  }
  std::size_t n_;
  std::vector<double> dt_, val_, sum_;
  std::size_t cap_ = 0, head_ = 0, count_ = 0;
  double span_ = 0.0;
};

std::string event_text(double t, const std::string& what) {
  return fmt::format("t = {:.6f} s: {}", t, what);
}
// Appends a device's report of what it did to `what` ("name: text; ...").
void note(std::string& what, const Device& d, const std::string& text) {
  if (!text.empty()) what += (what.empty() ? "" : "; ") + d.name() + ": " + text;
}

// The checks of the run's step that need no device (its count, the output step, the
// fundamental); returns the warnings.
std::vector<std::string> check_run_step(const Scenario& s) {
  const SimulationParams& sim = s.simulation;
  const double w0 = s.base.omega0_rad_s(), h = sim.step_s;
  // A run of more steps than any EMT study needs is refused (an RMS run of the same scenario is
  // not: the limit is this engine's).
  if (sim.t_end_s / h > kMaxEmtSteps)
    throw InputError(s.where("simulation.t_end_s"), "simulation.t_end_s",
                     fmt::format("{:.3g} EMT steps of {} s: expected at most {:.0e} (shorten "
                                 "t_end_s or lengthen step_s)",
                                 sim.t_end_s / h, h, kMaxEmtSteps));
  // The output rows interpolate between steps: a step longer than the output step is refused here,
  // where the engine that uses step_s starts (the reader cannot know the engine).
  if (h > sim.output_step_s)
    throw InputError(s.where("simulation.step_s"), "simulation.step_s",
                     fmt::format("the EMT step {} s is longer than simulation.output_step_s = {} "
                                 "s: expected at most the output step",
                                 h, sim.output_step_s));
  std::vector<std::string> warnings;
  // The fundamental: at least about 60 steps per cycle (ω0·h ≤ 0.1).
  check_step(s, h, {{0.1 / w0, "the fundamental frequency (ω0·h ≤ 0.1)"}}, "the network", warnings);
  return warnings;
}

// One run of the EMT engine: the devices at their operating point, the circuit of the network
// and the devices, the switchings to come, the meters and the series. simulate_emt is its loop.
// Not copyable: the devices' attachments point into the circuit.
class EmtRun {
 public:
  EmtRun(const Scenario& s, const EmtOptions& options);
  EmtRun(const EmtRun&) = delete;
  EmtRun& operator=(const EmtRun&) = delete;

  // The start: measurements, the modes consistent with them, the first row, the switchings due
  // at t = 0.
  void start();
  bool before_end() const { return circuit_.t() < sim_.t_end_s - eps_ && !stopped_at_; }
  // One step: to the next grid instant, or shortened onto a switching or a predicted current
  // zero; then the switches that open or close there, and the damping after them.
  void step();
  SimulationResult finish(std::chrono::steady_clock::time_point wall_start);

 private:
  // The devices checked against the step and attached to the circuit; the circuit initialised.
  void attach_devices();
  // The series' columns, the waveforms' and the memory they will take.
  void set_up_outputs();
  // The faults' switching instants, in order.
  void schedule_switchings();

  // Before a step to t_next: the grid sources' voltages, the devices' sources or injections.
  void before_step(double t_next);
  // A circuit step to t_next of length dt and everything after it: the devices' measurements,
  // guards and states, the output rows, the switch currents remembered.
  void advance(double t_next, double dt, Integration rule);
  void control(double dt);
  void evaluate_guards(std::vector<std::vector<double>>& g);
  // The level check of every device until nothing changes; returns what changed.
  std::string settle();
  // Sign check of every guard over the last step: the actions of those that crossed in their
  // direction (kinks have none here), then the level check.
  void check_guards();
  // The output row of the present state; the metered channels as one-cycle averages.
  void fill_row(double dt);
  // Output rows at the multiples of output_step_s passed by the last step.
  void emit();
  // A diverged or non-finite state ends the run: the EMT engine never reports garbage.
  void check_state();

  // Fault f's instantaneous current from the network into the fault in phase k.
  double fault_current(std::size_t f, int k) const {
    const int el = net_.phase_switch[f][k];
    return el < 0 ? 0.0 : net_.phase_sign[f][k] * circuit_.current(el);
  }
  void remember_currents();
  // The predicted instant of the next zero of a switch's current, or +inf.
  double predicted_zero(int el) const;
  // Opens the switches whose current has crossed zero (or sits at one); returns whether any did.
  bool open_at_zeros(int landed);
  // A fault's last phase has opened: its interruption, and the devices told of the clearing.
  void fault_interrupted(std::size_t f);
  // The switchings due at the circuit's time: faults applied, clearing commands.
  bool switch_now();
  // Critical damping adjustment: two backward-Euler half steps after a switching.
  void damp();

  const Scenario& s_;
  const SimulationParams& sim_;
  const EmtOptions& options_;
  const double w0_, h_;
  // Instants closer than eps are one (1e-12 s at the default 20 µs): a tolerance relative to the
  // step, so that a 0.1 µs run's rounding residues are below it and its steps above it.
  const double eps_;
  std::vector<std::string> warnings_;
  DeviceSet devices_;
  const OutputLayout layout_;
  PortNetwork ports_;
  EmtCircuit circuit_;
  EmtNetwork net_;
  SimulationResult res_;
  const Device* wave_dev_ = nullptr;

  // Guards: the values after the last step (or the last action), per device.
  std::vector<std::vector<double>> g_prev_, g_now_;

  const double period_;
  std::vector<double> row_now_, row_prev_;
  std::vector<std::size_t> metered_;  // the devices' metered columns (the unprefixed are copies)
  std::optional<Meters> meters_;
  long k_out_ = 0;  // the next output instant: k_out_·output_step_s

  struct Switching {
    double t;
    std::size_t fault;
    bool close;
  };
  std::vector<Switching> sw_;
  std::size_t next_sw_ = 0;
  long steps_ = 0;
  long since_check_ = 0;  // steps since the last check_state
  std::optional<double> stopped_at_;

  // Opening switches (a cleared fault's, the breakers it trips) interrupt at their current's
  // next zero, as a fault arc and a breaker do (PSCAD's faults and breakers by default): opening
  // an inductive current at an instant would force L·di/dt spikes no real circuit shows. The
  // step is shortened to land on each predicted zero (linear in the last two samples).
  struct Opening {
    int el;
    std::size_t fault;
    double t_cmd;
    bool instant;  // fault.NAME.emt_interruption = "instant"
  };
  std::vector<Opening> opening_;
  std::vector<double> interrupted_;
  std::vector<std::array<double, 3>> fault_i_;  // for on_step
  std::vector<int> watched_;                    // every fault switch and breaker
  // The switch currents of the last two steps (by element).
  std::vector<double> i_last_, i_before_;
  double t_last_ = 0.0, t_before_ = -1.0;
  // A cycle without a current zero (a fault current's DC offset): open anyway, and say so.
  const double max_wait_s_;
  // The step grid is counted, not summed: k_grid is the last grid instant k·h reached (within
  // eps), and a step onto the grid ends exactly at (k_grid + 1)·h. Repeated additions t + h drift
  // from the grid by rounding (by more than a 0.1 µs step's tolerance within 10^5 steps), and a
  // step back onto a grid instant computed from the drifted time could fall below eps and never
  // be taken: the run stood still.
  long k_grid_ = 0;
};

EmtRun::EmtRun(const Scenario& s, const EmtOptions& options)
    : s_(s),
      sim_(s.simulation),
      options_(options),
      w0_(s.base.omega0_rad_s()),
      h_(sim_.step_s),
      eps_(5e-8 * h_),
      warnings_(check_run_step(s)),
      devices_(make_devices(s)),
      layout_(s, devices_, options.converter),
      ports_(s, devices_.buses()),
      circuit_(network_nodes(s)),
      period_(1.0 / s.base.f_hz),
      interrupted_(s.faults.size(), std::numeric_limits<double>::quiet_NaN()),
      fault_i_(s.faults.size(), std::array<double, 3>{}),
      max_wait_s_(10.0 / s.base.f_hz) {
  solve_steady_state(devices_, ports_);  // fixes every device's operating point
  const Eigen::VectorXcd v0 = network_phasors(s_, devices_);
  net_ = build_network(s_, v0, w0_, circuit_);
  attach_devices();
  set_up_outputs();
  for (auto& g : net_.grid_sources) g.frame.reset(w0_, h_, 0.0, 0.0);
  schedule_switchings();
  i_last_.assign(static_cast<std::size_t>(circuit_.num_elements()), 0.0);
  i_before_.assign(i_last_.size(), 0.0);
  for (const auto& f : net_.fault_switch) watched_.insert(watched_.end(), f.begin(), f.end());
  for (const auto& b : net_.breaker_switch) watched_.insert(watched_.end(), b.begin(), b.end());
}

void EmtRun::attach_devices() {
  std::vector<EmtAttachment> attach(devices_.all.size());
  for (std::size_t i = 0; i < devices_.all.size(); ++i) {
    EmtAttachment& a = attach[i];
    Device& d = *devices_.all[i];
    a.circuit = &circuit_;
    for (int k = 0; k < 3; ++k) a.node[k] = bus_node(d.bus(), k);
    a.omega0_rad_s = w0_;
    a.step_s = h_;
    a.s_base_mva = s_.base.s_base_mva;
    a.topologies = topology_views(s_, d.bus());
    try {
      d.emt_validate(a);
    } catch (const InputError& e) {
      // A device knows the key it refuses; the scenario knows where that key was written.
      if (!e.where().file.empty() || !e.where().override_text.empty()) throw;
      throw InputError(s_.where(e.key()), e.key(), e.message());
    }
    std::vector<EmtStepLimit> limits = d.emt_step_limits(a);
    check_step(s_, h_, limits, fmt::format("{} '{}'", d.kind(), d.name()), warnings_);
  }
  for (std::size_t i = 0; i < devices_.all.size(); ++i) devices_.all[i]->emt_attach(attach[i]);
  circuit_.initialize(0.0, net_.v_init);
}

void EmtRun::set_up_outputs() {
  res_.warnings = warnings_;
  res_.engine = "emt";
  res_.converter = layout_.selected_name();
  TimeSeries& ts = res_.series;
  ts.columns = layout_.recorded_names();
  res_.written_columns = layout_.written();
  // The waveforms are the selected converter's terminal.
  if (options_.waveforms && layout_.selected() == OutputLayout::kNone)
    throw InputError({}, "--waveforms",
                     "the waveforms are recorded at a converter's terminal, and the scenario "
                     "has no converter");
  wave_dev_ =
      layout_.selected() == OutputLayout::kNone ? nullptr : devices_.converters[layout_.selected()];
  if (options_.waveforms)
    res_.waveforms.columns = {"t_s", "v_a_pu", "v_b_pu", "v_c_pu", "i_a_pu", "i_b_pu", "i_c_pu"};
  // Every step makes a waveform row (and the steps shortened onto the breakers' current zeros).
  const std::uint64_t waveform_rows =
      options_.waveforms
          ? static_cast<std::uint64_t>(std::ceil(sim_.t_end_s / h_)) + 16 * s_.faults.size() + 16
          : 0;
  reserve_series(s_, ts, waveform_rows, options_.waveforms ? &res_.waveforms : nullptr);

  g_prev_.resize(devices_.all.size());
  g_now_.resize(devices_.all.size());
  for (std::size_t i = 0; i < devices_.all.size(); ++i) {
    g_prev_[i].resize(devices_.all[i]->guards().size());
    g_now_[i].resize(devices_.all[i]->guards().size());
  }
  row_now_.resize(layout_.size());
  // Without devices there is no unprefixed block, and the fault channels may still be metered.
  for (std::size_t c = devices_.all.empty() ? 1 : layout_.device_column(0); c < layout_.size(); ++c)
    if (layout_.metered(c)) metered_.push_back(c);
  meters_.emplace(metered_.size());
}

void EmtRun::schedule_switchings() {
  for (std::size_t f = 0; f < s_.faults.size(); ++f) {
    sw_.push_back({s_.faults[f].start_s, f, true});
    if (s_.faults[f].clearing_s() < sim_.t_end_s)
      sw_.push_back({s_.faults[f].clearing_s(), f, false});
  }
  std::stable_sort(sw_.begin(), sw_.end(), [](const auto& a, const auto& b) { return a.t < b.t; });
}

void EmtRun::evaluate_guards(std::vector<std::vector<double>>& g) {
  const double t = circuit_.t();
  for (std::size_t i = 0; i < devices_.all.size(); ++i)
    if (!g[i].empty()) devices_.all[i]->emt_guards(t, g[i].data());
}

std::string EmtRun::settle() {
  std::string what;
  const double t = circuit_.t();
  for (int iter = 0; iter < 10; ++iter) {
    bool changed = false;
    for (auto& d : devices_.all) {
      const std::string w = d->emt_settle(t);
      if (w.empty()) continue;
      changed = true;
      note(what, *d, w);
    }
    if (!changed) break;
  }
  return what;
}

void EmtRun::check_guards() {
  const double t = circuit_.t();
  evaluate_guards(g_now_);
  std::string what;
  bool fired = false;
  for (std::size_t i = 0; i < devices_.all.size(); ++i) {
    Device& d = *devices_.all[i];
    const auto& info = d.guards();
    for (std::size_t k = 0; k < info.size(); ++k) {
      if (info[k].kink) continue;
      const double a = g_prev_[i][k], b = g_now_[i][k];
      const bool falling = a > 0.0 && b <= 0.0, rising = a < 0.0 && b >= 0.0;
      const GuardDirection dir = info[k].direction;
      if ((falling && dir != GuardDirection::kRising) ||
          (rising && dir != GuardDirection::kFalling)) {
        fired = true;
        note(what, d, d.fire(static_cast<int>(k), rising ? 1 : -1, t));
      }
    }
  }
  if (fired) {
    const std::string more = settle();
    if (!more.empty()) what += (what.empty() ? "" : "; ") + more;
    evaluate_guards(g_prev_);
  } else {
    std::swap(g_prev_, g_now_);
  }
  if (!what.empty()) res_.events.push_back(event_text(t, what));
}

// Every step feeds the meters; the full row is needed only at the steps around an output
// instant (the emitted rows interpolate between two consecutive steps).
void EmtRun::fill_row(double dt) {
  const double t = circuit_.t();
  const double t_next_out = static_cast<double>(k_out_) * sim_.output_step_s;
  const bool full = t_next_out <= t + h_ * (1.0 + 1e-9);
  row_now_[0] = t;
  for (std::size_t i = 0; i < devices_.all.size(); ++i)
    devices_.all[i]->emt_outputs(t, row_now_.data() + layout_.device_column(i), !full);
  // The bus channels: the space vector of the bus's phase voltages, (2/3)(v_a + a·v_b +
  // a²·v_c), turned back by ω0·t: the phasor itself in a balanced state.
  const Complex back = layout_.buses().empty() ? Complex(1.0) : unit_phasor(-w0_ * t);
  for (std::size_t k = 0; k < layout_.buses().size(); ++k) {
    Complex vs = 0.0;
    for (int ph = 0; ph < 3; ++ph)
      vs += circuit_.voltage(bus_node(layout_.buses()[k], ph)) * std::conj(kPhaseShift[ph]);
    const Complex v = (2.0 / 3.0) * vs * back;
    row_now_[layout_.bus_column(k)] = std::abs(v);
    row_now_[layout_.bus_column(k) + 1] = rad_to_deg(std::arg(v));
  }
  // The fault channels: one-cycle rms of each phase current, √(2·mean(i²)) (a sinusoid of
  // amplitude I is the rms phasor I here), on the system base.
  if (layout_.has_fault_channels())
    for (std::size_t f = 0; f < s_.faults.size(); ++f)
      for (int k = 0; k < 3; ++k) {
        const double i = fault_current(f, k);
        row_now_[layout_.fault_column(f) + k] = 2.0 * i * i;
      }
  meters_->add(dt, row_now_, metered_, period_);
  if (layout_.has_fault_channels())
    for (std::size_t f = 0; f < s_.faults.size(); ++f)
      for (int k = 0; k < 3; ++k) {
        double& x = row_now_[layout_.fault_column(f) + k];
        x = std::sqrt(std::max(x, 0.0));
      }
  if (full) layout_.fill_unprefixed(row_now_);
  if (options_.waveforms) try {
      std::vector<double> w(7, 0.0);
      w[0] = t;
      for (int k = 0; k < 3; ++k) w[1 + k] = circuit_.voltage(bus_node(wave_dev_->bus(), k));
      wave_dev_->emt_bus_currents(w.data() + 4);
      res_.waveforms.rows.push_back(std::move(w));
    } catch (const std::bad_alloc&) {
      throw_out_of_memory(t, res_.waveforms, "the waveforms");
    }
}

void EmtRun::check_state() {
  const double t = circuit_.t();
  for (int nd = 0; nd < circuit_.nodes(); ++nd) {
    const double v = circuit_.voltage(nd);
    if (!(std::fabs(v) <= 1e3))  // also NaN
      throw NumericalError(t, fmt::format("node {} voltage {:.4g} pu", nd, v),
                           "the EMT solution diverged", NumericalError::Kind::kDiverged);
  }
  for (const auto& d : devices_.all)
    if (const std::string bad = d->emt_check(); !bad.empty())
      throw NumericalError(t, bad + "; " + d->emt_describe(), "the EMT solution diverged",
                           NumericalError::Kind::kDiverged);
}

// After each step: measurements, the discrete logic, every other state, the output row.
// Checked every few steps: a state that has diverged stays so, and the run ends within them.
void EmtRun::control(double dt) {
  for (auto& d : devices_.all) d->emt_measure(dt);
  check_guards();
  for (auto& d : devices_.all) d->emt_advance(dt);
  if (++since_check_ >= 8 || circuit_.t() >= sim_.t_end_s - eps_) {
    check_state();
    since_check_ = 0;
  }
  fill_row(dt);
}

void EmtRun::before_step(double t_next) {
  for (auto& g : net_.grid_sources) {
    double e_abc[3];
    phase_values_rot(g.u, g.frame.advance(t_next, 0.0), e_abc);
    if (g.coupled >= 0) {
      circuit_.set_coupled_source_voltages(g.coupled, {e_abc[0], e_abc[1], e_abc[2]});
      continue;
    }
    for (int k = 0; k < 3; ++k) circuit_.set_source_voltage(g.el[k], e_abc[k]);
  }
  for (auto& d : devices_.all) d->emt_before_step(t_next);
}

void EmtRun::advance(double t_next, double dt, Integration rule) {
  before_step(t_next);
  circuit_.step_to(t_next, dt, rule);
  ++steps_;
  control(dt);
  emit();
  remember_currents();
  if (options_.on_step) {
    for (std::size_t f = 0; f < fault_i_.size(); ++f)
      for (int k = 0; k < 3; ++k) fault_i_[f][k] = fault_current(f, k);
    options_.on_step(circuit_.t(), fault_i_);
  }
}

void EmtRun::emit() {
  // Output rows at the multiples of output_step_s passed by this step, interpolated linearly
  // (mode flags are not interpolated).
  const auto n_cols = layout_.size();
  TimeSeries& ts = res_.series;
  while (true) {
    const double t_out = static_cast<double>(k_out_) * sim_.output_step_s;
    if (t_out > row_now_[0] + eps_ || t_out > sim_.t_end_s + eps_) break;
    try {
      std::vector<double> r = row_now_;
      if (!row_prev_.empty() && row_now_[0] > row_prev_[0]) {
        const double a = (t_out - row_prev_[0]) / (row_now_[0] - row_prev_[0]);
        for (std::size_t i = 1; i < n_cols; ++i)
          if (!layout_.discrete(i)) r[i] = row_prev_[i] + a * (row_now_[i] - row_prev_[i]);
      }
      r[0] = t_out;
      if (options_.stop_when && !stopped_at_ && options_.stop_when(r)) stopped_at_ = t_out;
      ts.rows.push_back(layout_.records_all() ? std::move(r) : layout_.gather(r));
    } catch (const std::bad_alloc&) {
      throw_out_of_memory(t_out, ts, "the time series");
    }
    ++k_out_;
  }
  // The next fill_row rewrites every column of row_now.
  if (row_prev_.size() != row_now_.size()) row_prev_.resize(row_now_.size());
  std::swap(row_prev_, row_now_);
}

void EmtRun::remember_currents() {
  for (int el : watched_) {
    i_before_[el] = i_last_[el];
    i_last_[el] = circuit_.current(el);
  }
  t_before_ = t_last_;
  t_last_ = circuit_.t();
}

double EmtRun::predicted_zero(int el) const {
  const double i = circuit_.current(el), t = circuit_.t();
  if (i == 0.0) return t;
  if (!(t > t_before_)) return std::numeric_limits<double>::infinity();
  const double slope = (i - i_before_[el]) / (t - t_before_);
  if (slope == 0.0 || (i > 0.0) == (slope > 0.0)) return std::numeric_limits<double>::infinity();
  return t - i / slope;
}

bool EmtRun::open_at_zeros(int landed) {
  bool any = false;
  for (std::size_t k = 0; k < opening_.size();) {
    const int el = opening_[k].el;
    const double i = circuit_.current(el), ip = i_before_[el];
    const bool crossed = opening_[k].instant || el == landed || i == 0.0 || (i > 0.0) != (ip > 0.0);
    const bool overdue = circuit_.t() - opening_[k].t_cmd > max_wait_s_;
    if (!crossed && !overdue) {
      ++k;
      continue;
    }
    if (overdue)
      res_.warnings.push_back(fmt::format(
          "fault {}: a switch current had no zero for {:.0f} ms after the clearing command (DC "
          "offset); opened at t = {:.6f} s with {:.3g} pu",
          s_.faults[opening_[k].fault].name, 1e3 * max_wait_s_, circuit_.t(), i));
    circuit_.set_switch(el, false);
    const std::size_t f = opening_[k].fault;
    opening_.erase(opening_.begin() + static_cast<long>(k));
    any = true;
    if (std::none_of(opening_.begin(), opening_.end(),
                     [&](const Opening& o) { return o.fault == f; }))
      fault_interrupted(f);
  }
  return any;
}

void EmtRun::fault_interrupted(std::size_t f) {
  const double t = circuit_.t();
  interrupted_[f] = t;
  res_.events.push_back(event_text(
      t, fmt::format("fault {} interrupted ({})", s_.faults[f].name,
                     s_.faults[f].emt_interrupt_at_current_zero ? "every phase at its current zero"
                                                                : "at the clearing instant")));
  // The devices learn of the clearing when the network is the post-fault one (the phasor
  // engine's clearing instant).
  std::string what;
  for (auto& d : devices_.all) note(what, *d, d->on_fault_cleared(t));
  if (!what.empty()) {
    const std::string more = settle();
    if (!more.empty()) what += "; " + more;
    evaluate_guards(g_prev_);
    res_.events.push_back(event_text(t, what));
  }
}

bool EmtRun::switch_now() {
  bool any = false;
  while (next_sw_ < sw_.size() && sw_[next_sw_].t <= circuit_.t() + eps_) {
    const Switching& e = sw_[next_sw_++];
    const FaultParams& fp = s_.faults[e.fault];
    if (e.close) {
      for (int el : net_.fault_switch[e.fault]) circuit_.set_switch(el, true);
    } else {
      const bool instant = !fp.emt_interrupt_at_current_zero;
      for (int el : net_.fault_switch[e.fault])
        opening_.push_back({el, e.fault, circuit_.t(), instant});
      for (std::size_t b : fp.trip_branches)
        for (int el : net_.breaker_switch[b])
          opening_.push_back({el, e.fault, circuit_.t(), instant});
      any = any || instant;
    }
    res_.events.push_back(event_text(circuit_.t(), fault_event_text(s_, fp, e.close)));
    any = e.close || any;
  }
  if (any) open_at_zeros(-1);  // the instant openings
  return any;
}

void EmtRun::damp() {
  for (int half = 0; half < 2 && circuit_.t() < sim_.t_end_s - eps_ && !stopped_at_; ++half) {
    advance(circuit_.t() + h_ / 2, h_ / 2, Integration::kBackwardEuler);
    open_at_zeros(-1);
  }
}

void EmtRun::start() {
  for (auto& d : devices_.all) d->emt_measure(0.0);
  if (const std::string what = settle(); !what.empty())
    res_.events.push_back(event_text(0.0, what));
  evaluate_guards(g_prev_);
  for (auto& d : devices_.all) d->emt_advance(0.0);
  fill_row(0.0);
  emit();
  remember_currents();
  if (switch_now()) damp();
}

void EmtRun::step() {
  auto grid_time = [&](long k) { return static_cast<double>(k) * h_; };
  while (grid_time(k_grid_ + 1) <= circuit_.t() + eps_) ++k_grid_;
  const double t = circuit_.t();
  // The step's end: the next grid instant (back onto it after an instant off it: a switching,
  // a current zero), the end of the run, the next switching or a predicted current zero.
  double t_next = std::min(grid_time(k_grid_ + 1), sim_.t_end_s);
  bool at_switching = next_sw_ < sw_.size() && sw_[next_sw_].t <= t_next + eps_;
  if (at_switching) t_next = std::max(t, sw_[next_sw_].t);
  int landing = -1;
  for (const Opening& o : opening_) {
    const double tz = predicted_zero(o.el);
    if (tz < t_next - eps_) {
      t_next = std::max(t, tz);
      landing = o.el;
      at_switching = false;
    }
  }
  // A step of length h up to rounding (onto the grid, or onto a switching within eps of it) is
  // the step h itself: its factorisation, and h for the devices.
  const double dt = std::fabs(t_next - t - h_) <= 1e-6 * h_ ? h_ : t_next - t;
  if (dt > eps_) advance(t_next, dt, Integration::kTrapezoidal);
  const bool opened = !opening_.empty() && open_at_zeros(landing);
  const bool closed = at_switching && switch_now();
  if (opened || closed) damp();
}

SimulationResult EmtRun::finish(std::chrono::steady_clock::time_point wall_start) {
  check_state();
  res_.steps = steps_;
  res_.summary = summarize(s_, devices_, layout_, res_.series, period_, interrupted_);
  res_.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  res_.summary["engine"] = "emt";
  if (stopped_at_) res_.summary["stopped_early_s"] = *stopped_at_;
  res_.summary["emt_fundamental"] =
      "u_pu, p_mw, q_mvar: one-cycle moving averages of the PLL-frame dq quantities; the other "
      "columns: instantaneous PLL-frame values";
  res_.summary["steps"] = res_.steps;
  if (!net_.notes.empty()) res_.summary["notes"] = net_.notes;
  // An unbalanced fault says its type (a balanced one's entry is as it always was).
  for (const FaultParams& f : s_.faults)
    if (!f.balanced() && res_.summary.contains("faults") && res_.summary["faults"].contains(f.name))
      res_.summary["faults"][f.name]["type"] = std::string(f.type_name());
  return std::move(res_);
}

}  // namespace

// The algorithm: from the devices' steady state and the network's phasor solution, fixed steps
// on the counted grid, each shortened to land on a switching or a predicted current zero; after
// every switching two backward-Euler half steps.
SimulationResult simulate_emt(const Scenario& scenario, const EmtOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  std::optional<Scenario> initialized;
  EmtRun run(dynamic_scenario(scenario, initialized, "simulate"), options);
  run.start();
  while (run.before_end()) run.step();
  return run.finish(wall_start);
}

}  // namespace ibrsim
