#include "rms/rms_model.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <Eigen/Dense>

#include "core/error.h"

namespace ibrsim {

namespace {
Complex port_voltage(const double* y, std::size_t p) {
  return {y[2 * p], y[2 * p + 1]};
}
void append(std::string& what, const std::string& device, const std::string& text) {
  if (text.empty()) return;
  what += (what.empty() ? "" : "; ") + device + ": " + text;
}
}  // namespace

std::string no_solution_hint(const DeviceSet& devices) {
  bool ideal = false, ideal_decoupled = false;
  for (const GflConverter* c : devices.converters) {
    const GflConverterParams& p = c->params();
    if (!p.dynamics.is_ideal()) continue;
    ideal = true;
    ideal_decoupled = ideal_decoupled || p.lvrt.strategy == LvrtStrategy::kDecoupled;
  }
  if (ideal_decoupled)
    return "; an ideal converter with the decoupled law on a fault has no equilibrium in general "
           "(eq. 11): give it inner dynamics";
  if (ideal)
    return "; an ideal converter's current is an algebraic function of its voltage, whose root "
           "can vanish after a slip (the paper's loss of synchronism by no solution): give it "
           "inner dynamics";
  return "";
}

RmsModel::RmsModel(const Scenario& s, DeviceSet& devices, NetworkRows& net,
                   const std::vector<Complex>& v_node, NegativeSequenceRows* neg)
    : devices_(&devices), net_(&net), neg_(neg) {
  const int np = static_cast<int>(net.nodes());
  neg_off_ = 2 * np;
  int off = 2 * np + (neg ? 2 * static_cast<int>(neg->size()) : 0);
  for (const auto& d : devices.all) {
    dev_off_.push_back(off);
    off += d->rms_size();
  }
  n_ = off;
  y0_.assign(n_, 0.0);
  diff_.assign(n_, 0.0);
  for (int p = 0; p < np; ++p) {
    y0_[2 * p] = v_node[p].real();
    y0_[2 * p + 1] = v_node[p].imag();
  }
  for (std::size_t i = 0; i < devices.all.size(); ++i) {
    const Device& d = *devices.all[i];
    d.rms_initial(y0_.data() + dev_off_[i]);
    const auto& vars = d.rms_variables();
    for (std::size_t k = 0; k < vars.size(); ++k)
      diff_[dev_off_[i] + static_cast<int>(k)] = vars[k].differential ? 1.0 : 0.0;
    root_off_.push_back(num_roots());
    const auto& guards = d.guards();
    for (std::size_t k = 0; k < guards.size(); ++k) {
      guard_of_root_.emplace_back(i, static_cast<int>(k));
      root_dir_.push_back(static_cast<int>(guards[k].direction));
    }
  }
  set_faults(std::vector<bool>(s.faults.size(), false));
}

void RmsModel::set_faults(const std::vector<bool>& active, const std::vector<bool>& tripped) {
  active_faults_ = active;
  tripped_ = tripped;
  tripped_.resize(active.size(), false);
  net_->set_topology(active_faults_, tripped_);
  if (neg_) neg_->set_topology(active_faults_, tripped_);
}

Complex RmsModel::device_voltage(std::size_t i, const double* y) const {
  return port_voltage(y, net_->node_of_device(i));
}

bool RmsModel::residual(double t, const double* y, const double* yp, double* r) const {
  std::vector<Complex>& inj = injection_;
  inj.assign(net_->nodes(), 0.0);
  const auto& all = devices_->all;
  if (neg_) i2_.assign(neg_->size(), 0.0);
  std::size_t m = 0;  // the next negative-sequence source (sources_ is in device order)
  for (std::size_t i = 0; i < all.size(); ++i) {
    const std::size_t p = net_->node_of_device(i);
    const int o = dev_off_[i];
    if (neg_ && m < neg_->size() && neg_->sources()[m] == i) {
      inj[p] += all[i]->rms_residual_unbalanced(
          t, port_voltage(y, p), port_voltage(y + neg_off_, m), y + o, yp + o, r + o, &i2_[m]);
      ++m;
    } else {
      inj[p] += all[i]->rms_residual(t, port_voltage(y, p), y + o, yp + o, r + o);
    }
  }
  if (neg_) neg_->add_fault_injection(i2_.data(), inj.data());
  net_->residual(y, inj.data(), r);
  if (neg_) neg_->residual(y, y + neg_off_, i2_.data(), r + neg_off_);
  for (int k = 0; k < n_; ++k)
    if (!std::isfinite(r[k])) return false;
  return true;
}

std::vector<Complex> RmsModel::device_injections(double t, const double* y) const {
  const std::vector<double> yp(n_, 0.0);
  std::vector<double> r(n_);
  const auto& all = devices_->all;
  std::vector<Complex> inj(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) {
    const int o = dev_off_[i];
    inj[i] = all[i]->rms_residual(t, device_voltage(i, y), y + o, yp.data() + o, r.data() + o);
  }
  return inj;
}

std::vector<Complex> RmsModel::negative_sequence_currents(double t, const double* y) const {
  if (!neg_) return {};
  const std::vector<double> yp(n_, 0.0);
  std::vector<double> r(n_);
  std::vector<Complex> i2(neg_->size());
  for (std::size_t m = 0; m < neg_->size(); ++m) {
    const std::size_t i = neg_->sources()[m];
    const int o = dev_off_[i];
    devices_->all[i]->rms_residual_unbalanced(t, device_voltage(i, y),
                                              source_negative_voltage(m, y), y + o, yp.data() + o,
                                              r.data() + o, &i2[m]);
  }
  return i2;
}

Complex RmsModel::source_negative_voltage(std::size_t m, const double* y) const {
  return port_voltage(y + neg_off_, m);
}

std::vector<std::pair<std::size_t, Complex>> RmsModel::fault_injection(
    const std::vector<Complex>& i2) const {
  std::vector<std::pair<std::size_t, Complex>> out;
  if (!neg_) return out;
  std::vector<Complex> inj(net_->nodes(), 0.0);
  neg_->add_fault_injection(i2.data(), inj.data());
  for (std::size_t node : neg_->injection_nodes())
    out.emplace_back(net_->bus_of_node(node), inj[node]);
  return out;
}

std::vector<std::vector<int>> RmsModel::jacobian_pattern() const {
  std::vector<std::vector<int>> rows(n_);
  auto dep = [&](int row, int col) { rows[col].push_back(row); };
  const int np = static_cast<int>(net_->nodes());
  const auto& all = devices_->all;
  // A network row depends on the node voltages it holds (ports: its own; buses: Y's
  // neighbours), and, through the injections, on the voltage of every node with a device and on
  // every variable an injection depends on.
  for (int c = 0; c < 2 * np; ++c)
    for (int row : net_->voltage_rows(c)) dep(row, c);
  std::vector<bool> injects(static_cast<std::size_t>(np), false);
  std::vector<RmsPattern> patterns;
  for (std::size_t i = 0; i < all.size(); ++i) {
    patterns.push_back(all[i]->rms_pattern());
    const std::size_t p = net_->node_of_device(i);
    const std::vector<int> inj_rows = net_->injection_rows(p);
    for (int k : patterns.back().injection)
      for (int row : inj_rows) dep(row, dev_off_[i] + k);
    if (injects[p]) continue;
    injects[p] = true;
    for (int row : inj_rows) {
      dep(row, static_cast<int>(2 * p));
      dep(row, static_cast<int>(2 * p + 1));
    }
  }
  for (std::size_t i = 0; i < all.size(); ++i) {
    const int o = dev_off_[i];
    const int p = static_cast<int>(net_->node_of_device(i));
    const std::optional<std::size_t> m = neg_ ? neg_->source_of_device(i) : std::nullopt;
    for (const auto& [row, col] : patterns[i].entries) {
      int c = o + col;
      if (col == kBusVoltageRe || col == kBusVoltageIm) {
        c = 2 * p + (col == kBusVoltageIm ? 1 : 0);
      } else if (col == kNegativeVoltageRe || col == kNegativeVoltageIm) {
        if (!m) continue;  // no negative-sequence rows: v2 is 0
        c = neg_off_ + 2 * static_cast<int>(*m) + (col == kNegativeVoltageIm ? 1 : 0);
      }
      dep(o + row, c);
    }
  }
  if (neg_) {
    // The negative-sequence rows hold their own unknowns, the faults' node voltages and every
    // source's I2; the faults' nodes take the sources' I2 through the fault's injection.
    std::vector<int> i2_vars;
    for (std::size_t j = 0; j < neg_->size(); ++j) {
      const std::size_t i = neg_->sources()[j];
      for (int k : patterns[i].negative_injection) i2_vars.push_back(dev_off_[i] + k);
    }
    for (std::size_t m = 0; m < neg_->size(); ++m)
      for (int row : {neg_off_ + 2 * static_cast<int>(m), neg_off_ + 2 * static_cast<int>(m) + 1}) {
        dep(row, neg_off_ + 2 * static_cast<int>(m));
        dep(row, neg_off_ + 2 * static_cast<int>(m) + 1);
        for (std::size_t n : neg_->fault_nodes()) {
          dep(row, static_cast<int>(2 * n));
          dep(row, static_cast<int>(2 * n + 1));
        }
        for (int c : i2_vars) dep(row, c);
      }
    for (std::size_t n : neg_->fault_nodes())
      for (int row : net_->injection_rows(n))
        for (int c : i2_vars) dep(row, c);
  }
  for (auto& r : rows) {
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
  }
  return rows;
}

void RmsModel::roots(double t, const double* y, double* g) const {
  const auto& all = devices_->all;
  for (std::size_t i = 0; i < all.size(); ++i)
    if (!all[i]->guards().empty())
      all[i]->rms_guards(t, device_voltage(i, y), y + dev_off_[i], g + root_off_[i]);
}

RootOutcome RmsModel::on_roots(double t, const double* /*y*/, const int* found) {
  RootOutcome out;
  auto& all = devices_->all;
  for (int k = 0; k < num_roots(); ++k) {
    if (found[k] == 0) continue;
    const auto [i, g] = guard_of_root_[k];
    Device& d = *all[i];
    if (!d.guards()[g].kink) out.discrete = true;
    append(out.what, d.name(), d.fire(g, found[k], t));
  }
  return out;
}

std::string RmsModel::on_fault_cleared(double t) {
  std::string what;
  for (auto& d : devices_->all) append(what, d->name(), d->on_fault_cleared(t));
  return what;
}

std::string RmsModel::settle(double t, std::vector<double>& y, std::vector<double>& yp) {
  std::string what;
  auto& all = devices_->all;
  for (int iter = 0;; ++iter) {
    make_consistent(t, y, yp);
    bool changed = false;
    for (std::size_t i = 0; i < all.size(); ++i) {
      const std::string w =
          all[i]->rms_settle(t, device_voltage(i, y.data()), y.data() + dev_off_[i]);
      if (w.empty()) continue;
      changed = true;
      append(what, all[i]->name(), w);
    }
    if (!changed) return what;
    if (iter > 20)
      throw NumericalError(t, describe(y.data()),
                           "the LVRT logic does not settle after the event: the ideal converter's "
                           "voltage jumps back and forth across U_low (give it a measurement "
                           "filter or an exit hysteresis)",
                           NumericalError::Kind::kNoSolution);
  }
}

void RmsModel::make_consistent(double t, std::vector<double>& y, std::vector<double>& yp) const {
  std::vector<int> alg;
  for (int i = 0; i < n_; ++i)
    if (diff_[i] == 0.0) alg.push_back(i);
  const auto na = static_cast<Eigen::Index>(alg.size());
  std::vector<double> zero(n_, 0.0), r(n_), rp(n_);
  // The algebraic residuals; +inf where the residual is not finite (never accepted).
  auto f = [&](const std::vector<double>& yy, Eigen::VectorXd& out) {
    const bool finite = residual(t, yy.data(), zero.data(), r.data());
    out.resize(na);
    for (Eigen::Index a = 0; a < na; ++a)
      out(a) = finite ? r[alg[a]] : std::numeric_limits<double>::infinity();
  };
  Eigen::VectorXd fa;
  f(y, fa);
  int it = 0;
  for (; it < 60 && std::isfinite(fa.norm()) && fa.norm() > 1e-12; ++it) {
    Eigen::VectorXd dx;
    if (newton_step_) {
      dx = newton_step_(t, y, alg, fa);
      if (dx.size() != na) break;
    } else {
      Eigen::MatrixXd J(na, na);
      for (Eigen::Index b = 0; b < na; ++b) {
        std::vector<double> yb = y;
        const double h = 1e-8 * std::max(1.0, std::fabs(y[alg[b]]));
        yb[alg[b]] += h;
        Eigen::VectorXd fb;
        f(yb, fb);
        J.col(b) = (fb - fa) / h;
      }
      if (!J.allFinite()) break;
      dx = J.fullPivLu().solve(-fa);
    }
    double lambda = 1.0;
    std::vector<double> yn;
    Eigen::VectorXd fn;
    for (int ls = 0; ls < 40; ++ls, lambda /= 2.0) {
      yn = y;
      for (Eigen::Index a = 0; a < na; ++a) yn[alg[a]] += lambda * dx(a);
      f(yn, fn);
      if (fn.norm() < fa.norm()) break;
    }
    if (!(fn.norm() < fa.norm())) break;
    y = yn;
    fa = fn;
  }
  if (!(fa.norm() <= 1e-8))
    throw NumericalError(
        t, describe(y.data()),
        fmt::format("the algebraic ({}) equations have no solution after the "
                    "event (residual {:.3g}){}",
                    devices_->converters.empty() ? "network and device" : "network and control",
                    fa.norm(), no_solution_hint(*devices_)),
        NumericalError::Kind::kNoSolution);
  // y' of the differential variables: F is linear in y' with a diagonal coefficient.
  std::vector<double> ones(n_, 1.0);
  const bool ok0 = residual(t, y.data(), zero.data(), r.data());
  const bool ok1 = residual(t, y.data(), ones.data(), rp.data());
  if (!ok0 || !ok1)
    throw NumericalError(t, describe(y.data()), "the model's derivatives are not finite");
  yp.assign(n_, 0.0);
  for (int i = 0; i < n_; ++i)
    if (diff_[i] != 0.0) yp[i] = -r[i] / (rp[i] - r[i]);
}

std::string RmsModel::check_states(const double* y) const {
  const auto& all = devices_->all;
  for (std::size_t i = 0; i < all.size(); ++i)
    if (std::string bad = all[i]->rms_check(device_voltage(i, y), y + dev_off_[i]); !bad.empty())
      return bad;
  return "";
}

std::string RmsModel::describe(const double* y) const {
  std::string out;
  const auto& all = devices_->all;
  const std::size_t shown = std::min(all.size(), kDescribedDevices);
  for (std::size_t i = 0; i < shown; ++i)
    out += (out.empty() ? "" : "; ") + all[i]->rms_describe(device_voltage(i, y), y + dev_off_[i]);
  if (shown < all.size()) out += fmt::format("; and {} more devices", all.size() - shown);
  return out;
}

}  // namespace ibrsim
