// The network as the sparse RMS formulation sees it (docs/ARCHITECTURE.md, "Two network
// formulations"): every bus is a node whose voltage is an unknown, and the network's rows are the
// current balance of each bus,
//   Σ_j Y_bj·V_j − I_src,b − Σ_{devices at b} I_d = 0,
// with Y the bus admittance matrix of the topology in force (branches, shunts, the Norton
// admittances of the sources, the applied faults as shunts; tripped branches open) and I_src the
// sources' Norton currents, each row divided by max(1, |Y_bb|): a residual in volts rather than
// in amperes, whose rounding floor (about 1e-16·|Y_bb|) stays far below the solvers' 1e-12
// however stiff the bus (a short line's 1/z is 1e4 pu). A bus whose voltage is fixed (an ideal
// source, a bolted shunt or an applied bolted fault) has the row V_b − V_fixed = 0 instead. One
// topology per set of applied faults and tripped branches, built once and cached; its pattern is
// always a subset of the full network's (faults only add to the diagonal, trips only remove), so
// that one symbolic factorisation serves a whole run.
#pragma once

#include <map>
#include <optional>
#include <utility>
#include <vector>

#include <Eigen/Sparse>

#include "core/complex.h"
#include "io/scenario.h"
#include "network/sequence_network.h"

namespace ibrsim {

struct BusTopology {
  // Row-major Y with the rows of fixed buses left empty.
  Eigen::SparseMatrix<Complex, Eigen::RowMajor> y;
  std::vector<Complex> i_src;     // the Norton currents of the sources behind an impedance
  std::vector<bool> fixed;        // a fixed bus: its row is V_b − v_fixed[b]
  std::vector<Complex> v_fixed;   // 0 where not fixed
  std::vector<double> row_scale;  // 1 / max(1, |Y_bb|) (1 for a fixed bus)
  // The bus voltages with every device open: a guess for the steady state's Newton.
  std::vector<Complex> v_open;
  // The applied unbalanced fault, in the faults' order (its positive-sequence shunt is among the
  // shunts of y), with its sequence equivalent (sim/ports.h FaultedTopology).
  std::optional<FaultSequenceEquivalent> unbalanced;
  std::size_t unbalanced_fault = 0;
};

class BusNetwork {
 public:
  explicit BusNetwork(const Scenario& s);

  std::size_t size() const { return neighbours_.size(); }
  const Scenario& scenario() const { return *scenario_; }
  // The buses any topology can couple bus b's row to (itself included), sorted: the full
  // network's pattern of Y.
  const std::vector<std::size_t>& neighbours(std::size_t b) const { return neighbours_[b]; }

  // The topology with the faults flagged in `active` applied and the branches of those flagged
  // in `tripped` open (empty: none). Throws InputError (the scenario file, the faults named)
  // when that network is singular: a bus with no path to a source or to ground, or a bus fixed
  // to two voltages.
  const BusTopology& topology(const std::vector<bool>& active,
                              const std::vector<bool>& tripped = {});
  const BusTopology& pre_fault() { return topology(std::vector<bool>(fault_count_, false)); }
  // As PortNetwork::set_device_sequence.
  void set_device_sequence(DeviceSequenceShunts seq) { seq_ = std::move(seq); }

 private:
  const Scenario* scenario_;
  std::size_t fault_count_;
  std::optional<DeviceSequenceShunts> seq_;
  std::vector<std::vector<std::size_t>> neighbours_;
  std::map<std::pair<std::vector<bool>, std::vector<bool>>, BusTopology> cache_;
};

// The current balance of bus b's row (its real and imaginary parts in r[0], r[1]), for node
// voltages v (two doubles per bus) and the devices' injections at b.
inline void bus_row(const BusTopology& top, std::size_t b, const double* v, Complex injected,
                    double* r) {
  if (top.fixed[b]) {
    r[0] = v[2 * b] - top.v_fixed[b].real();
    r[1] = v[2 * b + 1] - top.v_fixed[b].imag();
    return;
  }
  Complex sum = -top.i_src[b] - injected;
  for (Eigen::SparseMatrix<Complex, Eigen::RowMajor>::InnerIterator e(top.y,
                                                                      static_cast<Eigen::Index>(b));
       e; ++e)
    sum += e.value() * Complex(v[2 * e.col()], v[2 * e.col() + 1]);
  r[0] = top.row_scale[b] * sum.real();
  r[1] = top.row_scale[b] * sum.imag();
}

}  // namespace ibrsim
