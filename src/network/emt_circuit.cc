#include "network/emt_circuit.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>
#include <tuple>

#include <Eigen/KLUSupport>
#include <Eigen/LU>

#include <fmt/format.h>

#include "core/error.h"

namespace ibrsim {

struct EmtCircuit::Factor {
  Eigen::SparseMatrix<double> g;
  Eigen::KLU<Eigen::SparseMatrix<double>> lu;
  // Small circuits (one converter's network): the inverse, whose product with the right-hand
  // side costs less than KLU's two triangular solves at this size (docs/ARCHITECTURE.md).
  bool dense = false;
  Eigen::MatrixXd inverse;
  // Each element's companion coefficients for this step and rule (coefficients()).
  std::vector<Coefficients> coef;
  std::vector<CoupledCoefficients> coupled;  // each coupled R-L's
};

namespace {
// Up to this many nodes the solve is by the dense inverse.
constexpr int kDenseNodes = 32;
}  // namespace

EmtCircuit::EmtCircuit(int nodes) : n_(nodes), v_(nodes + 1, 0.0), injection_(nodes, 0.0) {}
EmtCircuit::~EmtCircuit() = default;

int EmtCircuit::push(Element el) {
  Hot h{el.kind, el.a < 0 ? n_ : el.a, el.b < 0 ? n_ : el.b};
  h.ratio = el.ratio;
  h.no_l = el.l == 0.0;
  h.c = el.c;
  hot_.push_back(h);
  el_.push_back(std::move(el));
  return static_cast<int>(el_.size()) - 1;
}

int EmtCircuit::add_with_ratio(Element el, double ratio) {
  IBRSIM_CHECK(ratio > 0.0 && std::isfinite(ratio), "a tap ratio must be positive");
  el.ratio = ratio;
  return push(std::move(el));
}
int EmtCircuit::add_resistor(int a, int b, double r, double ratio) {
  IBRSIM_CHECK(r > 0.0, "resistance must be positive");
  return add_with_ratio({Kind::kR, a, b, r, 0.0, 0.0, {}, true}, ratio);
}
int EmtCircuit::add_series_rl(int a, int b, double r, double l, double ratio) {
  IBRSIM_CHECK(l > 0.0 && r >= 0.0, "series RL needs L > 0, R >= 0");
  return add_with_ratio({Kind::kRL, a, b, r, l, 0.0, {}, true}, ratio);
}
int EmtCircuit::add_series_rc(int a, int b, double r, double c, double ratio) {
  IBRSIM_CHECK(c > 0.0 && r >= 0.0, "series RC needs C > 0, R >= 0");
  return add_with_ratio({Kind::kRC, a, b, r, 0.0, c, {}, true}, ratio);
}
void EmtCircuit::set_primary(int k, const std::array<int, 3>& nodes,
                             const std::array<double, 3>& c) {
  IBRSIM_CHECK(k >= 0 && k < num_elements(), "no such element");
  Element& e = el_[k];
  IBRSIM_CHECK(e.kind == Kind::kR || e.kind == Kind::kRL || e.kind == Kind::kRC,
               "only an R, R-L or R-C element has a primary");
  for (int n : nodes) IBRSIM_CHECK(n >= -1 && n < n_, "a primary node must be a node or ground");
  e.coupled = true;
  hot_[k].coupled = true;
  grouped_ = 0;  // its stamp in scatter_
  e.pn = nodes;
  e.pc = c;
  // Ground (−1) adds nothing to the element's voltage: a zero coefficient on node 0 stamps
  // nothing either.
  for (int m = 0; m < 3; ++m)
    if (e.pn[m] < 0) e.pn[m] = 0, e.pc[m] = 0.0;
  last_ = nullptr;
  lu_.clear();
}
int EmtCircuit::add_capacitor(int a, int b, double c) {
  IBRSIM_CHECK(c > 0.0, "capacitance must be positive");
  return push({Kind::kC, a, b, 0.0, 0.0, c, {}, true});
}
int EmtCircuit::add_source(int a, double r, double l, std::function<double(double)> e) {
  IBRSIM_CHECK(l > 0.0 || r > 0.0, "a source needs an impedance");
  const int k = push({Kind::kSource, -1, a, r, l, 0.0, std::move(e), true});
  hot_[k].e_prev = el_[k].e(t_);  // e(t) of a fixed source, kept as time advances
  return k;
}
int EmtCircuit::add_controlled_source(int a, double r, double l, double e0) {
  IBRSIM_CHECK(l > 0.0 || r > 0.0, "a source needs an impedance");
  const int k = push({Kind::kControlled, -1, a, r, l, 0.0, {}, true});
  hot_[k].e_prev = hot_[k].e_next = e0;
  return k;
}

int EmtCircuit::add_switch(int a, int b, double r_on, bool closed) {
  IBRSIM_CHECK(r_on > 0.0, "switch on-resistance must be positive");
  return push({Kind::kSwitch, a, b, r_on, 0.0, 0.0, {}, closed});
}

int EmtCircuit::add_coupled_rl(const std::array<int, 3>& a, const std::array<int, 3>& b,
                               const Matrix3& r, const Matrix3& l) {
  for (int k = 0; k < 3; ++k)
    IBRSIM_CHECK(a[k] >= -1 && a[k] < n_ && b[k] >= -1 && b[k] < n_ && a[k] != b[k],
                 "a coupled R-L's phases join two different nodes");
  Coupled c;
  c.a = a;
  c.b = b;
  c.r = r;
  c.l = l;
  coupled_.push_back(c);
  last_ = nullptr;
  lu_.clear();
  return static_cast<int>(coupled_.size()) - 1;
}
int EmtCircuit::add_coupled_source(const std::array<int, 3>& node, const Matrix3& r,
                                   const Matrix3& l, const std::array<double, 3>& e0) {
  const int k = add_coupled_rl({-1, -1, -1}, node, r, l);
  coupled_[k].source = true;
  coupled_[k].e_prev = coupled_[k].e_next = e0;
  return k;
}
void EmtCircuit::set_coupled_source_voltages(int group, const std::array<double, 3>& e_next) {
  coupled_[group].e_next = e_next;
}
void EmtCircuit::set_coupled_initial_currents(int group, const std::array<double, 3>& i) {
  coupled_[group].i = i;
}

namespace {
using Matrix3 = EmtCircuit::Matrix3;
// The inverse of a regular 3×3 matrix (by its adjugate); nullopt when singular.
std::optional<Matrix3> inverse3(const Matrix3& m) {
  Matrix3 adj{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int i1 = (j + 1) % 3, i2 = (j + 2) % 3, j1 = (i + 1) % 3, j2 = (i + 2) % 3;
      adj[i][j] = m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1];
    }
  const double det = m[0][0] * adj[0][0] + m[0][1] * adj[1][0] + m[0][2] * adj[2][0];
  double scale = 0.0;
  for (const auto& row : m)
    for (double x : row) scale = std::max(scale, std::fabs(x));
  if (!(std::fabs(det) > 1e-14 * scale * scale * scale)) return std::nullopt;
  for (auto& row : adj)
    for (double& x : row) x /= det;
  return adj;
}
Matrix3 product3(const Matrix3& x, const Matrix3& y) {
  Matrix3 p{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) p[i][j] += x[i][k] * y[k][j];
  return p;
}
}  // namespace

EmtCircuit::CoupledCoefficients EmtCircuit::coupled_coefficients(const Coupled& c, double h,
                                                                 Integration rule) const {
  // Trapezoidal: G = (R + 2L/h)⁻¹, C = 2L/h − R; backward Euler: G = (R + L/h)⁻¹, C = L/h.
  const bool trap = rule == Integration::kTrapezoidal;
  const double k = trap ? 2.0 / h : 1.0 / h;
  Matrix3 m{}, cm{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      m[i][j] = c.r[i][j] + k * c.l[i][j];
      cm[i][j] = trap ? k * c.l[i][j] - c.r[i][j] : k * c.l[i][j];
    }
  const std::optional<Matrix3> g = inverse3(m);
  if (!g)
    throw NumericalError(t_, fmt::format("coupled R-L, step {} s", h),
                         "a coupled R-L's companion matrix R + L·k/h is singular");
  return {*g, product3(*g, cm)};
}

// hist = G·e_next + G·u_{n−1} + G·C·i_{n−1} (trapezoidal; backward Euler without G·u_{n−1}),
// u_{n−1} with the source's e at the last step.
void EmtCircuit::coupled_history(const CoupledCoefficients& co, Coupled& c, bool trap) {
  std::array<double, 3> u{};
  for (int k = 0; k < 3; ++k)
    u[k] = trap ? coupled_voltage(c, k) + (c.source ? c.e_prev[k] : 0.0) : 0.0;
  for (int k = 0; k < 3; ++k) {
    double hk = 0.0;
    for (int j = 0; j < 3; ++j)
      hk += co.g[k][j] * (u[j] + (c.source ? c.e_next[j] : 0.0)) + co.gc[k][j] * c.i[j];
    c.hist[k] = hk;
  }
}

void EmtCircuit::set_switch(int k, bool closed) {
  if (el_[k].closed != closed) last_ = nullptr;  // another topology
  el_[k].closed = closed;
  if (!closed) hot_[k].i = 0.0;
}
bool EmtCircuit::switch_closed(int k) const {
  return el_[k].closed;
}

void EmtCircuit::set_initial_current(int k, double i) {
  IBRSIM_CHECK(k >= 0 && k < num_elements(), "no such element");
  hot_[k].i = i;
}

void EmtCircuit::initialize(double t0, const std::vector<double>& v) {
  IBRSIM_CHECK(v.size() + 1 == v_.size(), "initial voltages sized for another circuit");
  t_ = t0;
  std::copy(v.begin(), v.end(), v_.begin());
  // An R-C's capacitor voltage: v_ab = R·i + v_c.
  for (std::size_t k = 0; k < el_.size(); ++k) {
    const Element& e = el_[k];
    Hot& x = hot_[k];
    if (e.kind == Kind::kRC) x.vc = element_voltage(k) - e.r * x.i;
    if (e.kind == Kind::kSource) x.e_prev = e.e(t_);
  }
}

double EmtCircuit::power(int k) const {
  return element_voltage(static_cast<std::size_t>(k)) * hot_[k].i;
}

// The companion i_n = g·v_ab,n + hist: g and the history coefficient c, which depend only on
// the element, the step, the rule and the switch.
EmtCircuit::Coefficients EmtCircuit::coefficients(const Element& e, double h,
                                                  Integration rule) const {
  const bool trap = rule == Integration::kTrapezoidal;
  switch (e.kind) {
    case Kind::kR:
      return {1.0 / e.r, 0.0};
    case Kind::kSwitch:
      return {e.closed ? 1.0 / e.r : 0.0, 0.0};
    case Kind::kRL:
    case Kind::kSource:
    case Kind::kControlled:
      // L di/dt + R i = v. Trapezoidal: g = 1/(R + 2L/h), c = 2L/h − R; backward Euler:
      // g = 1/(R + L/h), c = L/h. A source without L: g = 1/R.
      if (e.kind != Kind::kRL && e.l == 0.0) return {1.0 / e.r, 0.0};
      if (trap) return {1.0 / (e.r + 2.0 * e.l / h), 2.0 * e.l / h - e.r};
      return {1.0 / (e.r + e.l / h), e.l / h};
    case Kind::kC:
      // i = C dv/dt. Trapezoidal: g = 2C/h; backward Euler: g = C/h.
      return {(trap ? 2.0 : 1.0) * e.c / h, 0.0};
    case Kind::kRC:
      // v = R i + v_c, C dv_c/dt = i. Trapezoidal: g = 1/(R + h/(2C)), c = h/(2C);
      // backward Euler: g = 1/(R + h/C).
      if (trap) return {1.0 / (e.r + h / (2.0 * e.c)), h / (2.0 * e.c)};
      return {1.0 / (e.r + h / e.c), 0.0};
  }
  return {0.0, 0.0};
}

void EmtCircuit::group() {
  by_kind_.clear();
  sources_.clear();
  for (int kind = 0; kind < 7; ++kind) {
    kind_start_[static_cast<std::size_t>(kind)] = by_kind_.size();
    for (std::size_t k = 0; k < el_.size(); ++k)
      if (static_cast<int>(el_[k].kind) == kind) by_kind_.push_back(static_cast<int>(k));
  }
  kind_start_[7] = by_kind_.size();
  scatter_.clear();
  for (const Element& e : el_) {
    const bool source = e.kind == Kind::kSource || e.kind == Kind::kControlled;
    scatter_.push_back({source      ? kNone
                        : e.coupled ? kCoupled
                        : e.a < 0   ? kNone
                                    : e.a,
                        e.b, e.ratio});
  }
  for (std::size_t k = 0; k < el_.size(); ++k)
    if (el_[k].kind == Kind::kSource) sources_.push_back(static_cast<int>(k));
  grouped_ = el_.size();
}

const EmtCircuit::Factor& EmtCircuit::factor(double h, Integration rule) {
  if (last_ && h == last_h_ && rule == last_rule_) return *last_;
  last_h_ = h;
  last_rule_ = rule;
  std::vector<bool> sw;
  for (const auto& e : el_)
    if (e.kind == Kind::kSwitch) sw.push_back(e.closed);
  // By the step's bits: a key rounded to picoseconds would give a 0.1 µs run's landing steps of
  // 0.2 ps and 0.4 ps one factorisation.
  const auto key = std::make_tuple(sw, std::bit_cast<std::uint64_t>(h), static_cast<int>(rule));
  auto it = lu_.find(key);
  if (it != lu_.end()) return *(last_ = it->second.get());
  std::vector<Eigen::Triplet<double>> trip;
  auto f = std::make_unique<Factor>();
  f->coef.reserve(el_.size());
  for (const auto& e : el_) {
    f->coef.push_back(coefficients(e, h, rule));
    const double g = f->coef.back().g;
    if (g == 0.0) continue;
    if (e.coupled) {
      for (int m = 0; m < 3; ++m) {
        for (int j = 0; j < 3; ++j) trip.emplace_back(e.pn[m], e.pn[j], g * e.pc[m] * e.pc[j]);
        if (e.b >= 0) {
          trip.emplace_back(e.pn[m], e.b, -g * e.pc[m]);
          trip.emplace_back(e.b, e.pn[m], -g * e.pc[m]);
        }
      }
      if (e.b >= 0) trip.emplace_back(e.b, e.b, g);
      continue;
    }
    // A source stamps like a branch from ground; a tap ratio t scales node a's side by 1/t.
    if (e.a >= 0) trip.emplace_back(e.a, e.a, g / (e.ratio * e.ratio));
    if (e.b >= 0) trip.emplace_back(e.b, e.b, g);
    if (e.a >= 0 && e.b >= 0) {
      trip.emplace_back(e.a, e.b, -g / e.ratio);
      trip.emplace_back(e.b, e.a, -g / e.ratio);
    }
  }
  for (const Coupled& c : coupled_) {
    f->coupled.push_back(coupled_coefficients(c, h, rule));
    const Matrix3& g = f->coupled.back().g;
    // i_k = Σ_j G_kj·(v_a,j − v_b,j) + hist_k flows out of a_k into b_k.
    for (int m = 0; m < 3; ++m)
      for (int j = 0; j < 3; ++j) {
        if (c.a[m] >= 0 && c.a[j] >= 0) trip.emplace_back(c.a[m], c.a[j], g[m][j]);
        if (c.b[m] >= 0 && c.b[j] >= 0) trip.emplace_back(c.b[m], c.b[j], g[m][j]);
        if (c.a[m] >= 0 && c.b[j] >= 0) trip.emplace_back(c.a[m], c.b[j], -g[m][j]);
        if (c.b[m] >= 0 && c.a[j] >= 0) trip.emplace_back(c.b[m], c.a[j], -g[m][j]);
      }
  }
  f->g.resize(n_, n_);
  f->g.setFromTriplets(trip.begin(), trip.end());
  f->lu.compute(f->g);
  if (f->lu.info() != Eigen::Success)
    throw NumericalError(t_, fmt::format("{} nodes, step {} s", n_, h),
                         "the EMT conductance matrix is singular (a node without a path to "
                         "ground in the present switch state)");
  if (n_ <= kDenseNodes) {
    f->dense = true;
    f->inverse = Eigen::MatrixXd(f->g).partialPivLu().inverse();
  }
  last_ = f.get();
  lu_.emplace(key, std::move(f));
  return *last_;
}

void EmtCircuit::step(double h, Integration rule) {
  step_to(t_ + h, h, rule);
}

// Bit for bit the step of one loop over the elements in their order: each element's history
// and update are its own, in any order (by kind here); only the sums into the right-hand side
// have an order, and they are made in the elements' order.
void EmtCircuit::step_to(double t_next, double h, Integration rule) {
  const Factor& f = factor(h, rule);
  if (grouped_ != el_.size()) group();
  const bool trap = rule == Integration::kTrapezoidal;
  const Coefficients* co = f.coef.data();
  hist_.resize(el_.size());
  double* hist = hist_.data();
  for (int k : sources_) hot_[k].e_next = el_[k].e(t_next);
  const double* v = v_.data();
  // The elements of one kind, by index.
  auto kind = [&](Kind what) {
    const auto w = static_cast<std::size_t>(what);
    return std::span<const int>(by_kind_.data() + kind_start_[w],
                                kind_start_[w + 1] - kind_start_[w]);
  };
  // hist of i_n = g·v_ab,n + hist, from the state at the previous step.
  for (int k : kind(Kind::kR)) hist[k] = 0.0;
  for (int k : kind(Kind::kSwitch)) hist[k] = 0.0;
  // R-L, trapezoidal: hist = g·(v_{n−1} + (2L/h − R)·i_{n−1}); backward Euler: g·(L/h)·i_{n−1}.
  if (trap)
    for (int k : kind(Kind::kRL))
      hist[k] = co[k].g * (element_voltage(static_cast<std::size_t>(k)) + co[k].c * hot_[k].i);
  else
    for (int k : kind(Kind::kRL)) hist[k] = co[k].g * co[k].c * hot_[k].i;
  // C, trapezoidal: hist = −(g·v_{n−1} + i_{n−1}); backward Euler: −g·v_{n−1}.
  if (trap)
    for (int k : kind(Kind::kC))
      hist[k] = -(co[k].g * element_voltage(static_cast<std::size_t>(k)) + hot_[k].i);
  else
    for (int k : kind(Kind::kC)) hist[k] = -co[k].g * element_voltage(static_cast<std::size_t>(k));
  // R-C, trapezoidal: v_c,n = v_c,n−1 + h/(2C)(i_n + i_{n−1}) ->
  // i_n = (v_n − v_c,n−1 − h/(2C)·i_{n−1}) / (R + h/(2C)); backward Euler: −v_c,n−1·g.
  for (int k : kind(Kind::kRC))
    hist[k] = trap ? -co[k].g * (hot_[k].vc + co[k].c * hot_[k].i) : -co[k].g * hot_[k].vc;
  // The branch ground→a holds e(t) in series with R-L: the R-L sees e − v_a; current a-ward is
  // i: i_n = g·(e_n − v_n) + g·(vrl_{n−1} + c·i_{n−1}) (trapezoidal), the stamp using v_ab = −v_n.
  for (Kind src : {Kind::kSource, Kind::kControlled})
    for (int k : kind(src)) {
      const Hot& e = hot_[k];
      const Coefficients& c = co[k];
      if (e.no_l)
        hist[k] = c.g * e.e_next;
      else if (trap)
        hist[k] = c.g * e.e_next + c.g * (e.e_prev - v[e.b] + c.c * e.i);
      else
        hist[k] = c.g * e.e_next + c.g * c.c * e.i;
    }
  rhs_.resize(n_);
  double* rhs = rhs_.data();
  std::copy(injection_.begin(), injection_.end(), rhs);
  for (std::size_t k = 0; k < scatter_.size(); ++k) {
    const Scatter& e = scatter_[k];
    const double hk = hist[k];
    // i_ab = g·v_ab + hist flows out of a into b: −hist at a, +hist at b (node a sees i/t); a
    // source injects hist into its node (b).
    if (e.a >= 0) {
      rhs[e.a] -= e.ratio == 1.0 ? hk : hk / e.ratio;
    } else if (e.a == kCoupled) {
      const Element& c = el_[k];
      for (int m = 0; m < 3; ++m) rhs[c.pn[m]] -= c.pc[m] * hk;
    }
    // Ground is tested here: summing the discarded sums into a slot of its own made one chain of
    // dependent additions of every element to ground (a third of the step).
    if (e.b >= 0) rhs[e.b] += hk;
  }
  for (std::size_t k = 0; k < coupled_.size(); ++k) {
    Coupled& c = coupled_[k];
    coupled_history(f.coupled[k], c, trap);
    for (int m = 0; m < 3; ++m) {
      if (c.a[m] >= 0) rhs[c.a[m]] -= c.hist[m];
      if (c.b[m] >= 0) rhs[c.b[m]] += c.hist[m];
    }
  }
  if (f.dense)
    solution_.noalias() = f.inverse * rhs_;
  else
    solution_ = f.lu.solve(rhs_);  // same size every step: no reallocation
  for (int i = 0; i < n_; ++i) v_[static_cast<std::size_t>(i)] = solution_(i);
  for (Kind src : {Kind::kSource, Kind::kControlled})
    for (int k : kind(src)) {
      Hot& e = hot_[k];
      e.i = hist[k] - co[k].g * v[e.b];  // into node b
      e.e_prev = e.e_next;
    }
  for (Kind branch : {Kind::kR, Kind::kSwitch, Kind::kRL, Kind::kC})
    for (int k : kind(branch))
      hot_[k].i = co[k].g * element_voltage(static_cast<std::size_t>(k)) + hist[k];
  for (int k : kind(Kind::kRC)) {
    Hot& e = hot_[k];
    const double vab = element_voltage(static_cast<std::size_t>(k));
    const double i_prev = e.i;
    e.i = co[k].g * vab + hist[k];
    e.vc += (trap ? 0.5 * h * (e.i + i_prev) : h * e.i) / e.c;
  }
  for (std::size_t k = 0; k < coupled_.size(); ++k) {
    Coupled& c = coupled_[k];
    const Matrix3& g = f.coupled[k].g;
    std::array<double, 3> u{};
    for (int m = 0; m < 3; ++m) u[m] = coupled_voltage(c, m);
    for (int m = 0; m < 3; ++m)
      c.i[m] = g[m][0] * u[0] + g[m][1] * u[1] + g[m][2] * u[2] + c.hist[m];
    c.e_prev = c.e_next;
  }
  std::fill(injection_.begin(), injection_.end(), 0.0);
  t_ = t_next;
}

}  // namespace ibrsim
