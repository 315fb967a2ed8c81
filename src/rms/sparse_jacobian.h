// The RMS engine's linear-solver piece for the bus formulation (rms/network_rows.h, BusRows):
// IDA's Newton matrix J = ∂F/∂y + c_j·∂F/∂y' as a sparse matrix (CSC, the structure of
// RmsModel::jacobian_pattern, fixed for the run) factorised by KLU (rms/klu_solver.h). Its
// entries come in two parts:
//  - where the bus rows meet the voltages, the topology's Y (exact, no differences);
//  - each device's rows and its injection's part in its bus rows, by differences of that device
//    alone (Device::rms_residual with one of its variables, or its bus voltage, moved): a
//    device's columns cost a few evaluations of one device, not of the whole model, so that the
//    matrix costs in proportion to the system's size;
//  - with negative-sequence sources (rms/negative_sequence_rows.h), the rows of their V2
//    unknowns: linear in the fault's node voltage and the sources' I2, their coefficients by
//    unit differences of those rows alone, chained with each source's ∂I2/∂(its variables) from
//    its own differences (Device::rms_residual_unbalanced); the fault's injection at its bus
//    (an open conductor's at both ends of its branch) likewise.
// The increments are IDA's (as GroupedDenseJacobian's), and the partials are reused over
// several matrix requests in the same way.
#pragma once

#include <optional>
#include <utility>
#include <vector>

#include <ida/ida.h>
#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nvector.h>
#include <Eigen/Dense>
#include <Eigen/Sparse>

#include "rms/ida_handle.h"
#include "rms/jacobian_piece.h"
#include "rms/network_rows.h"
#include "rms/rms_model.h"

namespace ibrsim {

class SparseBusJacobian final : public JacobianPiece {
 public:
  SparseBusJacobian(const RmsModel& model, const BusRows& rows, double rtol, double atol);

  // Creates the sparse matrix and the KLU solver (owned by `ida`) and makes them IDA's linear
  // solver, with `jac_fn` as its Jacobian function (one that calls evaluate()).
  void attach(Ida& ida, IDALsJacFn jac_fn) override;
  // The next matrix request differences afresh and KLU chooses new pivots.
  void invalidate() override;
  // IDA's matrix request; 1 (recoverable) when a residual is not finite.
  int evaluate(double t, double cj, N_Vector y, N_Vector yp, N_Vector r, SUNMatrix jac) override;
  // The Newton step of RmsModel::make_consistent: dx = −J_aa⁻¹·fa over the algebraic
  // variables, with J = ∂F/∂y at (t, y, y' = 0); empty when J_aa is singular.
  Eigen::VectorXd newton_step(double t, const std::vector<double>& y, const std::vector<int>& alg,
                              const Eigen::VectorXd& fa);

  // J = ∂F/∂y + cj·∂F/∂y' at (t, y, y') as this piece assembles it (the tests compare it with
  // differences of the whole model; a linearisation reads it). Throws NumericalError when a
  // residual is not finite there.
  Eigen::SparseMatrix<double> matrix(double t, double cj, const double* y, const double* yp);

  long nonzeros() const { return static_cast<long>(row_.size()); }
  long full_factorizations() const;
  long refactorizations() const;

 private:
  // A column a device's differences fill: the nonzeros of its own rows in it, and of its bus's
  // two rows (−1 where its injection does not enter them).
  struct Column {
    int col;
    std::vector<std::pair<int, long>> rows;  // (the device's row, nonzero)
    long bus_re = -1, bus_im = -1;
    // A source's variable its I2 depends on: its nonzeros in the negative-sequence rows (two per
    // source) and in the bus rows of each unbalanced fault's node (two per node).
    std::vector<long> neg, fault;
  };
  long position(int row, int col) const;
  // The negative-sequence rows' own part (their unknowns, the faults' nodes) into dfdy_, and
  // their coefficients on the sources' I2 into dv2_di2_, fault_di2_.
  void negative_partials(const double* y);
  // A source j's column c: its ∂I2 (di2) through those coefficients into the negative-sequence
  // rows and the bus rows of the fault or open conductor applied (fault_k: per node it injects
  // at, its index among the fault nodes and among NegativeSequenceRows::injection_nodes).
  void add_negative_chain(const Column& c, std::size_t j, Complex di2,
                          const std::vector<std::pair<std::size_t, std::size_t>>& fault_k,
                          const BusTopology& top);
  // ∂F/∂y and ∂F/∂y' into dfdy_, dfdyp_ at (t, y, y'), h the step IDA is taking (0: none).
  bool partials(double t, double h, double cj, const double* y, const double* yp);

  const RmsModel* model_;
  const BusRows* rows_;
  double rtol_, atol_;
  void* mem_ = nullptr;
  SUNLinearSolver ls_ = nullptr;
  std::vector<sunindextype> colptr_, row_;    // CSC structure
  std::vector<std::vector<Column>> columns_;  // per device: its variables, then V_re, V_im
  // Per bus, the nonzeros of Y's four real parts for each of its neighbours (4 per neighbour).
  std::vector<std::vector<long>> y_pos_;
  std::vector<double> dfdy_, dfdyp_;
  std::vector<double> yl_, ypl_, r0_, r1_;  // scratch of one device
  // The negative-sequence rows (null without sources): the nonzeros of their diagonal, of their
  // columns at each fault node (per node: row-major, 2·sources rows × 2 columns); the rows'
  // derivatives on the sources' I2 (2·sources square, row-major: column 2j + (0 re, 1 im)); the
  // fault's injection per unit I2_j (re, im directions) at each of its injection nodes
  // (index j·nodes + q).
  const NegativeSequenceRows* neg_ = nullptr;
  std::vector<long> neg_diag_;
  std::vector<std::vector<long>> neg_fault_;
  std::vector<double> dv2_di2_;
  std::vector<std::pair<Complex, Complex>> fault_di2_;
  std::vector<double> ys_;
  std::vector<Complex> inj_;
  PartialsReuse reuse_;
};

}  // namespace ibrsim
