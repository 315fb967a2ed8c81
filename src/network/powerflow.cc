#include "network/powerflow.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numeric>

#include <Eigen/KLUSupport>
#include <Eigen/Sparse>

#include <fmt/format.h>

#include "core/complex.h"
#include "core/error.h"

namespace ibrsim {

std::optional<std::size_t> PowerSystemCase::find_bus(int id) const {
  for (std::size_t i = 0; i < buses.size(); ++i)
    if (buses[i].id == id) return i;
  return std::nullopt;
}

namespace {

using CSparse = Eigen::SparseMatrix<Complex>;
using RSparse = Eigen::SparseMatrix<double>;

// The four admittances of a pi section with its tap: I_f = y_ff V_f + y_ft V_t, I_t = y_tf V_f
// + y_tt V_t (MATPOWER's convention: the ideal transformer 1:t sits at the from end).
struct BranchAdmittance {
  Complex ff, ft, tf, tt;
  Complex t;  // the complex tap ratio·e^{j·shift}
};

BranchAdmittance branch_admittance(const PfBranch& br) {
  const Complex ys = 1.0 / Complex(br.r_pu, br.x_pu);
  const double tap = br.ratio == 0.0 ? 1.0 : br.ratio;
  const Complex t = std::polar(tap, deg_to_rad(br.shift_deg + clock_shift_deg(br.windings)));
  const Complex ytt = ys + Complex(0.0, br.b_pu / 2.0);
  return {ytt / (tap * tap), -ys / std::conj(t), -ys / t, ytt, t};
}

// The currents injected into the buses, I = Y·V.
void bus_currents(const CSparse& y, const std::vector<Complex>& v, std::vector<Complex>& out) {
  out.assign(v.size(), Complex(0.0));
  for (Eigen::Index k = 0; k < y.outerSize(); ++k)
    for (CSparse::InnerIterator e(y, k); e; ++e)
      out[static_cast<std::size_t>(e.row())] += e.value() * v[static_cast<std::size_t>(k)];
}

InputLocation where(const PowerSystemCase& c, int line) {
  return {c.file, line, ""};
}

// The buses each in-service branch joins, without those that touch an isolated bus.
bool branch_active(const PowerSystemCase& c, const PfBranch& br) {
  return br.in_service && c.buses[br.from].type != PfBusType::kIsolated &&
         c.buses[br.to].type != PfBusType::kIsolated;
}

void check_case(const PowerSystemCase& c) {
  if (!(c.base_mva > 0.0) || !std::isfinite(c.base_mva))
    throw InputError(where(c, 0), "baseMVA", "must be a positive number");
  if (c.buses.empty()) throw InputError(where(c, 0), "bus", "the case has no buses");
  for (const auto& b : c.buses) {
    for (double v : {b.pd_mw, b.qd_mvar, b.gs_mw, b.bs_mvar, b.vm_pu, b.va_deg})
      if (!std::isfinite(v))
        throw InputError(where(c, b.line), "bus",
                         fmt::format("bus {}: values must be finite", b.id));
    if (!(b.vm_pu > 0.0) && b.type != PfBusType::kIsolated)
      throw InputError(where(c, b.line), "bus",
                       fmt::format("bus {}: Vm must be positive, got {}", b.id, b.vm_pu));
  }
  for (const auto& g : c.generators) {
    IBRSIM_CHECK(g.bus < c.buses.size(), "generator bus index");
    if (!std::isfinite(g.pg_mw) || !std::isfinite(g.qg_mvar) || !(g.vg_pu > 0.0) ||
        !std::isfinite(g.vg_pu) || std::isnan(g.qmax_mvar) || std::isnan(g.qmin_mvar))
      throw InputError(where(c, g.line), "gen",
                       fmt::format("generator at bus {}: Pg, Qg must be finite, Vg positive, "
                                   "Qmax and Qmin numbers",
                                   c.buses[g.bus].id));
    if (g.qmax_mvar < g.qmin_mvar)
      throw InputError(where(c, g.line), "gen",
                       fmt::format("generator at bus {}: Qmax {} is below Qmin {}",
                                   c.buses[g.bus].id, g.qmax_mvar, g.qmin_mvar));
  }
  for (const auto& br : c.branches) {
    IBRSIM_CHECK(br.from < c.buses.size() && br.to < c.buses.size(), "branch bus index");
    for (double v : {br.r_pu, br.x_pu, br.b_pu, br.ratio, br.shift_deg})
      if (!std::isfinite(v))
        throw InputError(where(c, br.line), "branch",
                         fmt::format("branch {}-{}: values must be finite", c.buses[br.from].id,
                                     c.buses[br.to].id));
    if (br.ratio < 0.0)
      throw InputError(where(c, br.line), "branch",
                       fmt::format("branch {}-{}: tap ratio must be 0 (a line) or positive, got {}",
                                   c.buses[br.from].id, c.buses[br.to].id, br.ratio));
    if (br.from == br.to)
      throw InputError(where(c, br.line), "branch",
                       fmt::format("branch {}-{} joins a bus to itself", c.buses[br.from].id,
                                   c.buses[br.to].id));
    if (br.in_service && std::abs(Complex(br.r_pu, br.x_pu)) < 1e-12)
      throw InputError(where(c, br.line), "branch",
                       fmt::format("branch {}-{} has zero impedance (r = x = 0); merge the buses "
                                   "or give it an impedance",
                                   c.buses[br.from].id, c.buses[br.to].id));
  }
}

// Effective bus types: a PV bus without an in-service generator is PQ; each island gets a slack
// bus (its first slack with a generator, else its first PV bus). Throws for an energised island
// that has no generator to hold it.
std::vector<PfBusType> effective_types(const PowerSystemCase& c, std::vector<std::string>& notes) {
  const std::size_t n = c.buses.size();
  std::vector<bool> has_gen(n, false);
  for (const auto& g : c.generators)
    if (g.in_service) has_gen[g.bus] = true;
  std::vector<PfBusType> type(n);
  for (std::size_t i = 0; i < n; ++i) {
    type[i] = c.buses[i].type;
    const auto& b = c.buses[i];
    if (type[i] == PfBusType::kIsolated && (b.pd_mw != 0.0 || b.qd_mvar != 0.0 || has_gen[i]))
      notes.push_back(
          fmt::format("bus {} is isolated (type 4): its load ({} MW, {} MVAr) and "
                      "its generators are out of the solution",
                      b.id, b.pd_mw, b.qd_mvar));
    if (type[i] == PfBusType::kPV && !has_gen[i]) {
      type[i] = PfBusType::kPQ;
      notes.push_back(
          fmt::format("bus {} is PV without a generator in service: solved as PQ", c.buses[i].id));
    }
  }
  // Islands by union-find over the active branches.
  std::vector<std::size_t> parent(n);
  std::iota(parent.begin(), parent.end(), std::size_t{0});
  auto find = [&](std::size_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& br : c.branches)
    if (branch_active(c, br)) parent[find(br.from)] = find(br.to);
  std::vector<std::vector<std::size_t>> members(n);
  for (std::size_t i = 0; i < n; ++i)
    if (type[i] != PfBusType::kIsolated) members[find(i)].push_back(i);
  for (const auto& island : members) {
    if (island.empty()) continue;
    bool slack = false;
    for (std::size_t i : island) {
      if (type[i] == PfBusType::kSlack && !has_gen[i]) {
        type[i] = PfBusType::kPQ;
        notes.push_back(
            fmt::format("slack bus {} has no generator in service: solved as PQ", c.buses[i].id));
      }
      slack = slack || type[i] == PfBusType::kSlack;
    }
    if (slack) continue;
    auto pv = std::find_if(island.begin(), island.end(),
                           [&](std::size_t i) { return type[i] == PfBusType::kPV; });
    if (pv != island.end()) {
      type[*pv] = PfBusType::kSlack;
      notes.push_back(
          fmt::format("bus {} is the slack of its island (it has none)", c.buses[*pv].id));
      continue;
    }
    bool energised = false;
    for (std::size_t i : island) {
      const auto& b = c.buses[i];
      energised = energised || b.pd_mw != 0.0 || b.qd_mvar != 0.0;
    }
    if (!energised && island.size() == 1) {
      type[island[0]] = PfBusType::kIsolated;
      notes.push_back(fmt::format("bus {} has no branch in service and no load: left de-energised",
                                  c.buses[island[0]].id));
      continue;
    }
    std::vector<std::string> ids;
    for (std::size_t k = 0; k < std::min<std::size_t>(island.size(), 8); ++k)
      ids.push_back(std::to_string(c.buses[island[k]].id));
    throw InputError(where(c, c.buses[island[0]].line), "bus",
                     fmt::format("buses {}{} form an island with load but no generator to be "
                                 "its slack bus",
                                 fmt::join(ids, ", "), island.size() > 8 ? ", …" : ""));
  }
  return type;
}

CSparse admittance_matrix(const PowerSystemCase& c) {
  const auto n = static_cast<Eigen::Index>(c.buses.size());
  std::vector<Eigen::Triplet<Complex>> t;
  t.reserve(4 * c.branches.size() + c.buses.size());
  for (const auto& br : c.branches) {
    if (!branch_active(c, br)) continue;
    const auto y = branch_admittance(br);
    const auto f = static_cast<Eigen::Index>(br.from), k = static_cast<Eigen::Index>(br.to);
    t.emplace_back(f, f, y.ff);
    t.emplace_back(f, k, y.ft);
    t.emplace_back(k, f, y.tf);
    t.emplace_back(k, k, y.tt);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& b = c.buses[static_cast<std::size_t>(i)];
    // Diagonal always present, so every bus has a pivot candidate.
    t.emplace_back(i, i, Complex(b.gs_mw, b.bs_mvar) / c.base_mva);
  }
  CSparse y(n, n);
  y.setFromTriplets(t.begin(), t.end());
  y.makeCompressed();
  return y;
}

// The generators' share of a bus's reactive output: in proportion to their ranges when all are
// finite and the sum is positive, else equally.
void share_q(const PowerSystemCase& c, const std::vector<std::size_t>& gens, double q_total,
             std::vector<double>& q_out) {
  double range = 0.0, qmin = 0.0;
  bool finite = true;
  for (std::size_t g : gens) {
    const auto& gen = c.generators[g];
    finite = finite && std::isfinite(gen.qmax_mvar) && std::isfinite(gen.qmin_mvar);
    range += gen.qmax_mvar - gen.qmin_mvar;
    qmin += gen.qmin_mvar;
  }
  for (std::size_t g : gens) {
    const auto& gen = c.generators[g];
    q_out[g] = finite && range > 0.0
                   ? gen.qmin_mvar + (q_total - qmin) * (gen.qmax_mvar - gen.qmin_mvar) / range
                   : q_total / static_cast<double>(gens.size());
  }
}

class NewtonSolver {
 public:
  NewtonSolver(const CSparse& y, const std::vector<Complex>& s_spec) : y_(y), s_(s_spec) {}

  // Solves with the given types from `v`; returns true on convergence. Counts iterations.
  bool solve(const std::vector<PfBusType>& type, std::vector<Complex>& v,
             const PowerFlowOptions& opt, PowerFlowResult& r) {
    const std::size_t n = v.size();
    std::vector<std::size_t> pvpq, pq;
    std::vector<Eigen::Index> th_col(n, -1), vm_col(n, -1);
    for (std::size_t i = 0; i < n; ++i)
      if (type[i] == PfBusType::kPV || type[i] == PfBusType::kPQ) {
        th_col[i] = static_cast<Eigen::Index>(pvpq.size());
        pvpq.push_back(i);
      }
    for (std::size_t i = 0; i < n; ++i)
      if (type[i] == PfBusType::kPQ) {
        vm_col[i] = static_cast<Eigen::Index>(pvpq.size() + pq.size());
        pq.push_back(i);
      }
    const auto m = static_cast<Eigen::Index>(pvpq.size() + pq.size());
    Eigen::VectorXd f(m), dx(m);
    std::vector<Complex> current;
    Eigen::KLU<RSparse> lu;
    bool analysed = false;
    for (int it = 0;; ++it) {
      // Mismatch S(V) − S_spec, and where it is largest (a NaN counts as the largest).
      bus_currents(y_, v, current);
      double worst = -1.0;
      auto put = [&](Eigen::Index row, double value, std::size_t bus, bool is_q) {
        f[row] = value;
        if (!(std::abs(value) <= worst)) {
          worst = std::abs(value);
          r.max_mismatch_bus = bus;
          r.max_mismatch_is_q = is_q;
        }
      };
      for (std::size_t i = 0; i < n; ++i) {
        const Complex mis = v[i] * std::conj(current[i]) - s_[i];
        if (th_col[i] >= 0) put(th_col[i], mis.real(), i, false);
        if (vm_col[i] >= 0) put(vm_col[i], mis.imag(), i, true);
      }
      r.max_mismatch_pu = std::max(worst, 0.0);
      if (!std::isfinite(worst)) {
        r.failure = "the iteration diverged (non-finite mismatch)";
        return false;
      }
      if (worst <= opt.tolerance_pu) return true;
      if (it == opt.max_iterations) {
        r.failure = fmt::format("no convergence in {} iterations", opt.max_iterations);
        return false;
      }
      // Jacobian of [P(pvpq); Q(pq)] by [θ(pvpq); |V|(pq)]: for k ≠ i,
      // ∂S_i/∂θ_k = −j V_i conj(Y_ik V_k), ∂S_i/∂|V_k| = V_i conj(Y_ik V_k / |V_k|); on the
      // diagonal the terms j V_i conj(I_i) and conj(I_i) V_i / |V_i| are added.
      trip_.clear();
      for (Eigen::Index k = 0; k < y_.outerSize(); ++k) {
        const auto kk = static_cast<std::size_t>(k);
        if (th_col[kk] < 0 && vm_col[kk] < 0) continue;
        const Complex vk = v[kk], vk_unit = vk / std::abs(vk);
        for (CSparse::InnerIterator e(y_, k); e; ++e) {
          const auto i = static_cast<std::size_t>(e.row());
          if (th_col[i] < 0) continue;
          const Complex yv = e.value() * vk;
          Complex ds_dth = -kJ * v[i] * std::conj(yv);
          Complex ds_dvm = v[i] * std::conj(e.value() * vk_unit);
          if (i == kk) {
            ds_dth += kJ * v[i] * std::conj(current[i]);
            ds_dvm += std::conj(current[i]) * vk_unit;
          }
          add_entries(th_col[i], vm_col[i], th_col[kk], vm_col[kk], ds_dth, ds_dvm);
        }
      }
      RSparse jac(m, m);
      jac.setFromTriplets(trip_.begin(), trip_.end());
      jac.makeCompressed();
      if (!analysed) {
        lu.analyzePattern(jac);
        analysed = true;
      }
      lu.factorize(jac);
      if (lu.info() != Eigen::Success) {
        r.failure = fmt::format("the Jacobian is singular at iteration {}", it + 1);
        return false;
      }
      dx = lu.solve(-f);
      ++r.iterations;
      for (std::size_t i : pvpq) {
        double vm = std::abs(v[i]), va = std::arg(v[i]);
        va += dx[th_col[i]];
        if (vm_col[i] >= 0) vm += dx[vm_col[i]];
        // A magnitude that turns negative is the same phasor turned by π (as in MATPOWER);
        // only a non-finite one ends the iteration.
        if (!std::isfinite(vm) || !std::isfinite(va)) {
          r.failure = fmt::format("the iteration diverged at iteration {}", it + 1);
          return false;
        }
        v[i] = Complex(vm * std::cos(va), vm * std::sin(va));
      }
    }
  }

 private:
  void add_entries(Eigen::Index p_row, Eigen::Index q_row, Eigen::Index th, Eigen::Index vm,
                   Complex ds_dth, Complex ds_dvm) {
    if (th >= 0) {
      trip_.emplace_back(p_row, th, ds_dth.real());
      if (q_row >= 0) trip_.emplace_back(q_row, th, ds_dth.imag());
    }
    if (vm >= 0) {
      trip_.emplace_back(p_row, vm, ds_dvm.real());
      if (q_row >= 0) trip_.emplace_back(q_row, vm, ds_dvm.imag());
    }
  }

  const CSparse& y_;
  const std::vector<Complex>& s_;
  std::vector<Eigen::Triplet<double>> trip_;
};

}  // namespace

PowerFlowResult solve_power_flow(const PowerSystemCase& c, const PowerFlowOptions& opt) {
  // Below 1e-13 pu the mismatch is rounding error on a large case: no step can reduce it.
  if (!(opt.tolerance_pu >= 1e-13 && opt.tolerance_pu <= 1e-2))
    throw InputError({}, option_name(opt.naming, "tol"),
                     fmt::format("must be from 1e-13 to 1e-2 pu, got {}", opt.tolerance_pu));
  if (opt.max_iterations < 1 || opt.max_iterations > 1000)
    throw InputError({}, option_name(opt.naming, "max-iter"),
                     fmt::format("must be from 1 to 1000, got {}", opt.max_iterations));
  check_case(c);
  PowerFlowResult r;
  std::vector<PfBusType> type = effective_types(c, r.notes);
  const std::size_t n = c.buses.size();
  const CSparse y = admittance_matrix(c);

  std::vector<std::vector<std::size_t>> gens_at(n);
  for (std::size_t g = 0; g < c.generators.size(); ++g)
    if (c.generators[g].in_service) gens_at[c.generators[g].bus].push_back(g);

  // Start: the case's voltages (or 1 pu, 0°), generator buses at their set-points, slack
  // angles as given. Units at one bus that disagree on the set-point: the last in service
  // holds it, as in MATPOWER (runpf's `V0(gbus(k)) = gen(on(k), VG)` assigns in the order of
  // the gen rows, which ext2int sorts by bus stably, so the last row wins), and a note says so.
  std::vector<Complex> v(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto& b = c.buses[i];
    double vm = opt.flat_start ? 1.0 : b.vm_pu;
    const double va = opt.flat_start && type[i] != PfBusType::kSlack ? 0.0 : deg_to_rad(b.va_deg);
    if ((type[i] == PfBusType::kPV || type[i] == PfBusType::kSlack) && !gens_at[i].empty()) {
      const std::size_t last = gens_at[i].back();
      vm = c.generators[last].vg_pu;
      auto row = [&](std::size_t g) {
        const int line = c.generators[g].line;
        return fmt::format("mpc.gen row {}{}", g + 1,
                           line > 0 ? fmt::format(", line {}", line) : std::string());
      };
      for (std::size_t g : gens_at[i])
        if (c.generators[g].vg_pu != vm) {
          r.notes.push_back(
              fmt::format("bus {}: its generators in service set different voltages ({} pu in "
                          "{}, {} pu in {}); the last one's, {} pu, is held, as MATPOWER does",
                          b.id, c.generators[g].vg_pu, row(g), vm, row(last), vm));
          break;
        }
    }
    v[i] = type[i] == PfBusType::kIsolated ? Complex(0.0) : std::polar(vm, va);
  }

  // Specified injections; a generator fixed at its Q limit stays in it as a load would.
  std::vector<Complex> s(n);
  std::vector<bool> q_fixed(c.generators.size(), false);
  std::vector<double> q_fixed_at(c.generators.size(), 0.0);
  auto specify = [&] {
    for (std::size_t i = 0; i < n; ++i)
      s[i] = -Complex(c.buses[i].pd_mw, c.buses[i].qd_mvar) / c.base_mva;
    for (std::size_t g = 0; g < c.generators.size(); ++g) {
      const auto& gen = c.generators[g];
      if (!gen.in_service) continue;
      const double q = q_fixed[g] ? q_fixed_at[g] : gen.qg_mvar;
      s[gen.bus] += Complex(gen.pg_mw, q) / c.base_mva;
    }
  };
  specify();
  std::vector<Complex> current;
  for (;;) {
    NewtonSolver newton(y, s);
    r.converged = newton.solve(type, v, opt, r);
    if (!r.converged || !opt.enforce_q_limits) break;
    // Reactive output each PV bus needs, against its generators' summed limits.
    bool switched = false;
    bus_currents(y, v, current);
    for (std::size_t i = 0; i < n; ++i) {
      if (type[i] != PfBusType::kPV) continue;
      const double q_need = (v[i] * std::conj(current[i])).imag() * c.base_mva + c.buses[i].qd_mvar;
      double qmax = 0.0, qmin = 0.0;
      for (std::size_t g : gens_at[i]) {
        qmax += c.generators[g].qmax_mvar;
        qmin += c.generators[g].qmin_mvar;
      }
      const double tol = 1e-6 * c.base_mva;
      if (q_need <= qmax + tol && q_need >= qmin - tol) continue;
      const bool high = q_need > qmax;
      for (std::size_t g : gens_at[i]) {
        q_fixed[g] = true;
        q_fixed_at[g] = high ? c.generators[g].qmax_mvar : c.generators[g].qmin_mvar;
      }
      type[i] = PfBusType::kPQ;
      switched = true;
      r.notes.push_back(
          fmt::format("bus {} needs {:.3f} MVAr, beyond its generators' Q{} of "
                      "{:.3f}: PQ at the limit",
                      c.buses[i].id, q_need, high ? "max" : "min", high ? qmax : qmin));
    }
    if (!switched) break;
    ++r.q_limit_rounds;
    specify();
  }

  r.bus_types = type;
  r.vm_pu.resize(n);
  r.va_deg.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    r.vm_pu[i] = std::abs(v[i]);
    r.va_deg[i] = type[i] == PfBusType::kIsolated ? 0.0 : rad_to_deg(std::arg(v[i]));
  }
  // Injections at the solution, generator outputs, branch flows.
  bus_currents(y, v, current);
  r.gen_p_mw.assign(c.generators.size(), 0.0);
  r.gen_q_mvar.assign(c.generators.size(), 0.0);
  r.gen_at_q_limit.assign(c.generators.size(), false);
  for (std::size_t g = 0; g < c.generators.size(); ++g) {
    if (!c.generators[g].in_service) continue;
    r.gen_p_mw[g] = c.generators[g].pg_mw;
    r.gen_q_mvar[g] = q_fixed[g] ? q_fixed_at[g] : c.generators[g].qg_mvar;
    r.gen_at_q_limit[g] = q_fixed[g];
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (gens_at[i].empty() || type[i] == PfBusType::kPQ || type[i] == PfBusType::kIsolated)
      continue;
    const Complex s_gen =
        v[i] * std::conj(current[i]) * c.base_mva + Complex(c.buses[i].pd_mw, c.buses[i].qd_mvar);
    share_q(c, gens_at[i], s_gen.imag(), r.gen_q_mvar);
    if (type[i] == PfBusType::kSlack) {
      double others = 0.0;
      for (std::size_t k = 1; k < gens_at[i].size(); ++k)
        others += c.generators[gens_at[i][k]].pg_mw;
      r.gen_p_mw[gens_at[i].front()] = s_gen.real() - others;
    }
  }
  r.branch_flows.assign(c.branches.size(), {});
  for (std::size_t b = 0; b < c.branches.size(); ++b) {
    const auto& br = c.branches[b];
    if (!branch_active(c, br)) continue;
    const auto a = branch_admittance(br);
    const Complex vf = v[br.from], vt = v[br.to];
    const Complex sf = vf * std::conj(a.ff * vf + a.ft * vt) * c.base_mva;
    const Complex st = vt * std::conj(a.tf * vf + a.tt * vt) * c.base_mva;
    r.branch_flows[b] = {sf.real(), sf.imag(), st.real(), st.imag()};
    r.loss_mw += sf.real() + st.real();
    r.loss_mvar += sf.imag() + st.imag();
    // The series current flows from the tap's secondary (V_f / t) to the to end.
    const Complex vf_secondary = vf / a.t;
    const Complex i_series = (vf_secondary - vt) / Complex(br.r_pu, br.x_pu);
    r.series_loss_mvar += std::norm(i_series) * br.x_pu * c.base_mva;
    r.charging_mvar += br.b_pu / 2.0 * (std::norm(vf_secondary) + std::norm(vt)) * c.base_mva;
  }
  return r;
}

}  // namespace ibrsim
