#include "analysis/domain.h"

#include <atomic>
#include <cmath>

#include <fmt/format.h>

#include "core/error.h"
#include "core/work_pool.h"

namespace ibrsim {

namespace {

void refuse_motors(const Scenario& s) {
  if (!s.motors.empty())
    throw InputError(s.where(s.motor_load ? "network.motor_load" : "motor"),
                     s.motor_load ? "network.motor_load" : "motor",
                     "the stability domain is computed for impedance loads only (the paper's "
                     "Section IV-B); remove the induction motors");
}

}  // namespace

PllPlane make_pll_plane(const Scenario& s, const GflConverterParams& conv) {
  refuse_motors(s);
  // The post-fault system: the network after the first fault, without the branches it trips.
  const Network post = s.faults.empty() ? s.network : s.network_after(s.faults.front());
  IdealConverter c{thevenin_at(post, conv.bus), conv.s_mva / s.base.s_base_mva, conv.refs,
                   conv.lvrt};
  // A dip measured against the pre-fault voltage: the levels in force at the pre-fault point.
  if (conv.lvrt.reference == LvrtReference::kPreFault) {
    IdealConverter pre = c;
    pre.th = thevenin_at(s.network, conv.bus);
    const auto pts = aligned_points(pre);
    if (!pts.empty()) c.lvrt = lvrt_in_force(conv.lvrt, pts.front().u_pu);
  }
  const auto aligned = aligned_points(c);
  if (aligned.empty())
    throw NumericalError(-1.0, fmt::format("converter '{}'", conv.name),
                         "no post-fault operating point (eqs. 2-3 have no solution)");
  return PllPlane(c, conv.pll, aligned.front().delta_rad, aligned.front().u_pu);
}

namespace {

// Reverse-time integration of the stable manifold branch from a saddle until it leaves the window.
// A branch may start outside the window (the saddle next to it) and cross it; it stops when it
// leaves the window by ω or is a full turn outside it in δ. The raster clips what lies outside.
// Followed for at most kReverseHorizonS of reverse time, with step `dt`; points are kept at
// least every 5e-4 s of reverse time (a finer step does not grow the output).
constexpr double kReverseHorizonS = 200.0;

std::vector<DomainPoint> reverse_branch(const PllPlane& p, double d0, double x0, double dmin,
                                        double dmax, double wmax, double dt) {
  std::vector<DomainPoint> out;
  double d = d0, x = x0;
  bool entered = false;
  const long steps = static_cast<long>(kReverseHorizonS / dt);
  const long keep_every = std::max(1L, std::lround(5e-4 / dt));
  for (long n = 0; n < steps; ++n) {
    const double w = p.omega(d, x);
    if (n % keep_every == 0) out.push_back({rad_to_deg(d), w});
    const bool inside = d >= dmin && d <= dmax;
    if (inside) entered = true;
    if (std::fabs(w) > wmax || !p.valid(d) || (entered && !inside) || d < dmin - 2.0 * kPi ||
        d > dmax + 2.0 * kPi) {
      if (n % keep_every != 0) out.push_back({rad_to_deg(d), w});
      break;
    }
    double k1d, k1x, k2d, k2x, k3d, k3x, k4d, k4x;
    p.rhs(d, x, k1d, k1x);
    p.rhs(d - 0.5 * dt * k1d, x - 0.5 * dt * k1x, k2d, k2x);
    p.rhs(d - 0.5 * dt * k2d, x - 0.5 * dt * k2x, k3d, k3x);
    p.rhs(d - dt * k3d, x - dt * k3x, k4d, k4x);
    d -= dt / 6.0 * (k1d + 2 * k2d + 2 * k3d + k4d);
    x -= dt / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x);
  }
  return out;
}

// Raster of the window: 0 free, 1 boundary, 2 domain.
struct Raster {
  int n;
  double dmin, dmax, wmin, wmax;
  std::vector<char> cell;
  int ix(double d) const { return static_cast<int>((d - dmin) / (dmax - dmin) * n); }
  int iy(double w) const { return static_cast<int>((w - wmin) / (wmax - wmin) * n); }
  bool in(int i, int j) const { return i >= 0 && j >= 0 && i < n && j < n; }
  char& at(int i, int j) { return cell[static_cast<std::size_t>(j) * n + i]; }
};

// The raster spans kOmegaExtension times the window in ω: separatrices that leave the window
// through the top or bottom still close the domain off there.
constexpr double kOmegaExtension = 3.0;

Raster rasterize(const DomainResult& r, int n) {
  Raster g{n,
           r.delta_min_deg,
           r.delta_max_deg,
           kOmegaExtension * r.omega_min_rad_s,
           kOmegaExtension * r.omega_max_rad_s,
           std::vector<char>(static_cast<std::size_t>(n) * n, 0)};
  const double cd = (g.dmax - g.dmin) / n, cw = (g.wmax - g.wmin) / n;
  for (const auto& b : r.branches)
    for (std::size_t k = 1; k < b.size(); ++k) {
      const DomainPoint a = b[k - 1], c = b[k];
      const int m = 1 + static_cast<int>(std::ceil(
                            2.0 * std::max(std::fabs(c.delta_deg - a.delta_deg) / cd,
                                           std::fabs(c.omega_rad_s - a.omega_rad_s) / cw)));
      for (int s = 0; s <= m; ++s) {
        const double t = static_cast<double>(s) / m;
        const int i = g.ix(a.delta_deg + t * (c.delta_deg - a.delta_deg));
        const int j = g.iy(a.omega_rad_s + t * (c.omega_rad_s - a.omega_rad_s));
        if (g.in(i, j)) g.at(i, j) = 1;
      }
    }
  return g;
}

// Flood fill from the stable equilibrium; the domain share of the window ω ∈ [w_lo, w_hi],
// boundary cells next to the domain counted half.
double flood_area(Raster& g, double d_s_deg, double w_lo, double w_hi) {
  // Scanline-free flood fill on flat indices; a cell is marked when it is pushed.
  const int n = g.n;
  std::vector<int> stack;
  stack.reserve(static_cast<std::size_t>(n) * 8);
  auto push = [&](int i, int j) {
    if (g.in(i, j) && g.at(i, j) == 0) {
      g.at(i, j) = 2;
      stack.push_back(j * n + i);
    }
  };
  push(g.ix(d_s_deg), g.iy(0.0));
  long filled = 0;
  while (!stack.empty()) {
    const int idx = stack.back();
    stack.pop_back();
    ++filled;
    const int i = idx % n, j = idx / n;
    push(i + 1, j);
    push(i - 1, j);
    push(i, j + 1);
    push(i, j - 1);
  }
  (void)filled;
  long domain = 0, edge = 0, cells = 0;
  const int j0 = std::max(0, g.iy(w_lo)), j1 = std::min(g.n, g.iy(w_hi));
  for (int j = j0; j < j1; ++j)
    for (int i = 0; i < g.n; ++i) {
      ++cells;
      if (g.at(i, j) == 2)
        ++domain;
      else if (g.at(i, j) == 1 &&
               ((g.in(i + 1, j) && g.at(i + 1, j) == 2) ||
                (g.in(i - 1, j) && g.at(i - 1, j) == 2) ||
                (g.in(i, j + 1) && g.at(i, j + 1) == 2) || (g.in(i, j - 1) && g.at(i, j - 1) == 2)))
        ++edge;
    }
  return (static_cast<double>(domain) + 0.5 * static_cast<double>(edge)) /
         static_cast<double>(std::max(1L, cells));
}

}  // namespace

namespace {

void check_options(const DomainOptions& o) {
  auto fail = [&](const char* dashed, const std::string& what) {
    throw InputError({}, option_name(o.naming, dashed), what);
  };
  if (!(o.delta_half_width_deg >= 1.0 && o.delta_half_width_deg <= 360.0))
    fail("delta-half-width-deg", fmt::format("expected a half width between 1 and 360 deg, got {}",
                                             o.delta_half_width_deg));
  if (!(o.omega_max_rad_s > 0.0 && o.omega_max_rad_s <= 1e4))
    fail("omega-max", fmt::format("expected an omega window between 0 and 1e4 rad/s, got {}",
                                  o.omega_max_rad_s));
  if (!(o.grid_points >= 3 && o.grid_points <= 5001))
    fail("grid-points", fmt::format("expected 3 to 5001 points per axis, got {}", o.grid_points));
  if (!(o.raster >= 10 && o.raster <= 20000))
    fail("raster", fmt::format("expected 10 to 20000 cells, got {}", o.raster));
  if (!(o.t_max_s > 0.0 && o.t_max_s <= 1e4))
    fail("t-max-s", fmt::format("expected 0 < t_max_s <= 1e4 s, got {}", o.t_max_s));
  if (!(o.threads >= 0 && o.threads <= 4096))
    fail("threads", fmt::format("expected 0 (every core) to 4096 threads, got {}", o.threads));
}

}  // namespace

DomainResult stability_domain(const Scenario& s, const DomainOptions& opt) {
  refuse_motors(s);
  // studies/domain_study.h reduces these first (power flow, machines as sources).
  if (s.power_system || !s.machines.empty())
    throw InputError(s.where(s.power_system ? "network.matpower" : "machine"),
                     s.power_system ? "network.matpower" : "machine",
                     "the plane needs a network of fixed sources and impedances: reduce the "
                     "scenario with domain_study (studies/domain_study.h) first");
  check_options(opt);
  const GflConverterParams& conv = s.select_converter(opt.converter);
  const std::string pll_key = "converter." + conv.name + ".pll";
  // With K_i = 0 the PLL is first order: ω = K_p·U_cq(δ) is fixed by δ, the (δ, ω) plane is
  // not its state space, and its equilibria are neither nodes nor saddles of the plane.
  if (conv.pll.ki == 0.0)
    throw InputError(s.where(pll_key + ".ki"), pll_key + ".ki",
                     "the stability domain in the (delta, omega) plane is that of a second-order "
                     "PLL (ki > 0); with ki = 0 the PLL is first order and omega is fixed by "
                     "delta (its domain is the delta interval between the unstable equilibria, "
                     "see `ibrsim analyze`)");
  const PllPlane plane = make_pll_plane(s, conv);
  const double ds = plane.delta_s(), half = deg_to_rad(opt.delta_half_width_deg);
  // RK4 steps short enough for the fastest eigenvalue anywhere on the table (|λ·dt| <= 1).
  const double rate = plane.rate_bound();
  const double dt = std::min(1e-3, rate > 0.0 ? 1.0 / rate : 1e-3);
  // Forward runs long enough to settle: ten time constants of the slowest eigenvalue of the
  // stable equilibrium (K_i/K_p for a fast PLL), at least t_max_s.
  double slowest = 0.0;
  for (const auto& e : plane.equilibria())
    if (e.stable) {
      const double l = std::min(std::fabs(e.lambda1), std::fabs(e.lambda2));
      slowest = slowest == 0.0 ? l : std::min(slowest, l);
    }
  const double t_run = slowest > 0.0 ? std::max(opt.t_max_s, 10.0 / slowest) : opt.t_max_s;
  const double grid_steps =
      opt.method == DomainMethod::kReverse
          ? 0.0
          : static_cast<double>(opt.grid_points) * opt.grid_points * t_run / dt;
  const double branch_steps = opt.method == DomainMethod::kGrid ? 0.0 : kReverseHorizonS / (dt / 2);
  if (grid_steps > kDomainGridStepBudget || branch_steps > kDomainBranchStepBudget)
    throw InputError(
        s.where(pll_key + ".kp"), pll_key + ".kp",
        fmt::format(
            "kp = {}, ki = {}: the PLL's eigenvalues reach {:.3g} 1/s, which needs RK4 "
            "steps of {:.3g} s; the {} would take {:.3g} steps ({:.3g} s per run), "
            "beyond the budget of {:.3g} (lower kp, or for the grid use fewer "
            "--grid-points)",
            conv.pll.kp, conv.pll.ki, rate, dt,
            grid_steps > kDomainGridStepBudget ? "grid" : "reverse method",
            grid_steps > kDomainGridStepBudget ? grid_steps : branch_steps,
            grid_steps > kDomainGridStepBudget ? t_run : kReverseHorizonS,
            grid_steps > kDomainGridStepBudget ? kDomainGridStepBudget : kDomainBranchStepBudget));
  DomainResult r;
  r.step_s = dt;
  r.t_max_s = t_run;
  r.strategy = to_string(conv.lvrt.strategy);
  r.method = opt.method;
  r.delta_min_deg = rad_to_deg(ds - half);
  r.delta_max_deg = rad_to_deg(ds + half);
  r.omega_min_rad_s = -opt.omega_max_rad_s;
  r.omega_max_rad_s = opt.omega_max_rad_s;
  // Equilibria of one period, repeated by 2π across the window.
  for (const auto& e0 : plane.equilibria())
    for (int k = -2; k <= 2; ++k) {
      PlaneEquilibrium e = e0;
      e.delta_rad += 2.0 * kPi * k;
      if (e.delta_rad < ds - half - 1e-9 || e.delta_rad > ds + half + 1e-9) continue;
      (e.stable ? r.stable : r.unstable).push_back(e);
    }

  if (opt.method != DomainMethod::kGrid) {
    // The stable manifolds of the saddles in and next to the window bound the domain.
    for (const auto& e0 : plane.equilibria()) {
      if (e0.stable || e0.lambda1 <= 0.0 || e0.lambda2 >= 0.0) continue;
      for (int k = -1; k <= 1; ++k) {
        const double du = e0.delta_rad + 2.0 * kPi * k;
        if (du < ds - half - kPi || du > ds + half + kPi) continue;
        for (double sign : {1.0, -1.0}) {
          const double eps = 1e-5;
          auto b =
              reverse_branch(plane, du + sign * eps * e0.v_delta, sign * eps * e0.v_xi, ds - half,
                             ds + half, kOmegaExtension * opt.omega_max_rad_s * 1.02, dt / 2);
          if (b.size() > 1) r.branches.push_back(std::move(b));
        }
      }
    }
    // ω is resolved as finely inside the window as δ is.
    Raster g = rasterize(r, static_cast<int>(opt.raster * kOmegaExtension));
    r.area_reverse = flood_area(g, rad_to_deg(ds), r.omega_min_rad_s, r.omega_max_rad_s);
  }

  if (opt.method != DomainMethod::kReverse) {
    const int n = opt.grid_points;
    r.grid.assign(static_cast<std::size_t>(n) * n, {});
    std::atomic<long> timed_out{0};
    const long total = static_cast<long>(n) * n;
    auto classify = [&](long idx) {
      const int i = static_cast<int>(idx % n), j = static_cast<int>(idx / n);
      const double d = ds - half + 2.0 * half * i / (n - 1);
      const double w = r.omega_min_rad_s + (r.omega_max_rad_s - r.omega_min_rad_s) * j / (n - 1);
      bool late = false;
      const auto k =
          plane.valid(d) ? plane.settles_at(d, plane.xi(d, w), t_run, dt, &late) : std::nullopt;
      if (late) timed_out.fetch_add(1);
      r.grid[static_cast<std::size_t>(idx)] = {rad_to_deg(d), w, k && *k == 0 ? 1.0 : 0.0};
    };
    // Each point on the pool (core/work_pool.h); progress every 256 points or so.
    long reported = 0;
    WorkPool(opt.threads).run(total, classify, [&](long done) {
      if (opt.progress && done - reported >= 256) {
        reported = done;
        opt.progress(done, total);
      }
    });
    if (opt.progress) opt.progress(total, total);
    long stable = 0;
    for (const auto& g : r.grid) stable += g[2] > 0.5;
    r.area_grid = static_cast<double>(stable) / static_cast<double>(total);
    r.grid_timed_out = timed_out.load();
    if (r.grid_timed_out > 0)
      r.notes.push_back(fmt::format(
          "{} of {} grid points were still moving after t_max_s = {} s and are counted outside "
          "the domain",
          r.grid_timed_out, total, t_run));
  }
  if (r.area_reverse && r.area_grid) {
    // The grid's cells are (2·half / (n − 1)) wide: its area is uncertain by about one cell row
    // along the boundary; beyond a few percent the methods disagree.
    const double gap = std::fabs(*r.area_reverse - *r.area_grid);
    if (gap > 0.05)
      r.notes.push_back(fmt::format(
          "the methods differ by {:.3f} in area fraction (reverse {:.4f}, grid {:.4f}){}", gap,
          *r.area_reverse, *r.area_grid,
          r.grid_timed_out > 0 ? ": grid points that did not settle in t_max_s count as unstable"
                               : ": the grid is too coarse for the boundary, or the boundary "
                                 "is not closed by separatrices in the window"));
  }
  if (r.stable.empty()) r.notes.push_back("no stable post-fault equilibrium lies in the window");
  return r;
}

struct DomainMask::Impl {
  Raster raster;
};

DomainMask::DomainMask(const DomainResult& d, int cells)
    : impl_(std::make_unique<Impl>(Impl{rasterize(d, static_cast<int>(cells * kOmegaExtension))})) {
  flood_area(impl_->raster, 0.5 * (d.delta_min_deg + d.delta_max_deg), d.omega_min_rad_s,
             d.omega_max_rad_s);
}

DomainMask::~DomainMask() = default;

bool DomainMask::contains(double delta_deg, double omega_rad_s) const {
  Raster& g = impl_->raster;
  const int i = g.ix(delta_deg), j = g.iy(omega_rad_s);
  return g.in(i, j) && g.at(i, j) == 2;
}

}  // namespace ibrsim
