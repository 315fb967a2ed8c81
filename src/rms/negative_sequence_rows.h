// The negative-sequence network in the RMS DAE when devices inject negative-sequence current (a
// converter with `lvrt.negative_sequence` other than "none"; docs/MODEL.md §16, "Negative-
// sequence sources"). The fault's positive-sequence shunt Z_f1 (network/sequence_network.h) is
// exact only while the negative- and zero-sequence networks are passive; with current sources in
// the negative sequence the networks couple both ways, and this part of the DAE holds it:
//  - one unknown per source, its bus's negative-sequence voltage V2_m (real and imaginary part),
//    with the rows V2_m = Σ_j Z2(m, j)·I2_j − Z2(m, f)·I2_f: superposition in the negative-
//    sequence network without the unbalanced fault (its passive devices' shunts, the balanced
//    faults and trips of the topology in force), the sources' currents I2_j and the fault's
//    negative-sequence current I2_f;
//  - the fault: with e2 = Σ_j Z2(f, j)·I2_j, its negative-sequence network is e2 behind Z2, and it
//    draws I1 = (V1_f − κ·r²·e2)/Z_f1 (solve_fault_sequences), so the positive-sequence network
//    sees, besides the shunt Z_f1, an injection c·e2 at the fault's bus (fault_source_coupling).
// V1_f is a node of the positive-sequence rows: the fault's bus is a port (rms_setup.cc).
// An open conductor (a series fault, docs/MODEL.md §16 "Open conductors with negative-sequence
// sources") likewise: the superposition runs in the network with the break open (F' a bus of
// its own), e2' = Σ_j (Z2(F, j) − Z2(F', j))·I2_j is the sources' open-circuit voltage across
// the break, the break is Z_s1 in parallel with a current −c·e2' from F to F'
// (open_conductor_source_coupling), which, F' eliminated, injects g_F·e2' at F and g_T·e2' at
// the branch's to bus T (open_conductor_injection_pair): both are nodes (ports). The sources'
// rows take the break's I2 through the break's column, V2_m = Σ_j Z2(m, j)·I2_j + Z2b(m)·I2_b.
// Every relation is linear; the devices close the loop through their laws (I2 from V2).
#pragma once

#include <cstddef>
#include <map>
#include <optional>
#include <utility>
#include <vector>

#include "core/complex.h"
#include "io/scenario.h"
#include "network/sequence_network.h"
#include "rms/network_rows.h"
#include "sim/device_set.h"

namespace ibrsim {

class NegativeSequenceRows {
 public:
  // sources: the indices (in d.all) of the devices that inject negative-sequence current.
  // Throws InputError when a source's bus has no negative-sequence path to ground.
  NegativeSequenceRows(const Scenario& s, const DeviceSet& d, std::vector<std::size_t> sources,
                       const NetworkRows& net);

  std::size_t size() const { return sources_.size(); }
  const std::vector<std::size_t>& sources() const { return sources_; }
  // The index among the sources of device i, if it is one.
  std::optional<std::size_t> source_of_device(std::size_t i) const;
  void set_topology(const std::vector<bool>& active, const std::vector<bool>& tripped);

  // The fault's positive-sequence injection c·e2 at its node, or an open conductor's pair at
  // its two nodes (added to injected[node]), for the sources' currents i2 (system pu).
  void add_fault_injection(const Complex* i2, Complex* injected) const;
  // The nodes add_fault_injection adds to in the topology in force (none, one or two).
  const std::vector<std::size_t>& injection_nodes() const { return top_->injection_nodes; }
  // The rows V2_m − (…) (2·size() of them) from the node voltages y (positive sequence), the
  // negative-sequence unknowns v2 (2·size()) and the sources' currents i2.
  void residual(const double* y, const double* v2, const Complex* i2, double* r) const;
  // The positive-sequence node of every unbalanced fault's bus and of both ends of every open
  // conductor's branch (the nodes the rows depend on in some topology).
  const std::vector<std::size_t>& fault_nodes() const { return fault_nodes_; }

  // For the output channels, in the topology in force: the unbalanced fault applied (nullptr
  // for none), its solution, and the negative-sequence voltage of any bus.
  const FaultSequenceEquivalent* unbalanced() const;
  FaultSequenceSolution fault_solution(const double* y, const Complex* i2) const;
  // The applied open conductor's break solution at y (empty for none).
  BreakSequenceSolution break_solution(const double* y, const Complex* i2) const;
  // Both solutions at y, for the voltages below (solved once for every bus asked).
  struct Solution {
    FaultSequenceSolution fault;
    BreakSequenceSolution brk;
  };
  Solution solution(const double* y, const Complex* i2) const {
    return {fault_solution(y, i2), break_solution(y, i2)};
  }
  // Bus `bus`'s negative-sequence voltage (the sources' and the applied fault's or break's
  // parts).
  Complex negative_sequence_voltage_at(std::size_t bus, const Solution& sol,
                                       const Complex* i2) const;
  // Its zero-sequence voltage (the applied fault's or break's).
  Complex zero_sequence_voltage_at(std::size_t bus, const Solution& sol) const;

 private:
  struct Topology {
    std::optional<FaultSequenceEquivalent> fault;  // the unbalanced fault applied
    std::optional<std::size_t> fault_node;
    std::optional<BreakSequenceEquivalent> oc;  // the open conductor applied
    const Branch* oc_branch = nullptr;          // its branch
    std::size_t oc_from = 0, oc_to = 0;         // the nodes of F and T
    std::pair<Complex, Complex> oc_g;           // g_F, g_T
    std::vector<std::size_t> injection_nodes;
    // Column j: the negative-sequence voltage of every bus per unit I2 injected by source j
    // (with an open conductor, in the network with the break open: F' last).
    std::vector<std::vector<Complex>> z2;
  };
  Topology build(const std::vector<bool>& active, const std::vector<bool>& tripped) const;
  Complex e2(const Topology& t, const Complex* i2) const;

  const Scenario* s_;
  const NetworkRows* net_;
  std::vector<std::size_t> sources_, source_bus_, fault_nodes_;
  DeviceSequenceShunts shunts_;
  std::map<std::pair<std::vector<bool>, std::vector<bool>>, Topology> cache_;
  const Topology* top_ = nullptr;
};

}  // namespace ibrsim
