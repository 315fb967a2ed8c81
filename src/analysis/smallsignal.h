// Small-signal analysis of a semi-explicit DAE F(t, y, y') = 0 at an operating point (issue
// #27, docs/MODEL.md §17): the linearisation, the elimination of the algebraic variables and
// the dense eigen-analysis. Pure numerics on a residual function: the study
// (studies/smallsignal.h) gives it the RMS engine's model.
//
// With E = ∂F/∂y' and J = ∂F/∂y at (y0, y0'), the rows and columns split into the differential
// (x) and algebraic (z) variables, row k being variable k's. The model is semi-explicit: E is
// zero outside the differential block E_xx (checked). Then
//   E_xx·Δx' + J_xx·Δx + J_xz·Δz = 0,   J_zx·Δx + J_zz·Δz = 0,
//   A = −E_xx⁻¹·(J_xx − J_xz·J_zz⁻¹·J_zx)          (f_x − f_y·g_y⁻¹·g_x of the explicit form),
// so that Δx' = A·Δx. J by central differences of F, E by one-sided differences (F is linear in
// y', so they are exact up to rounding).
#pragma once

#include <complex>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>

namespace ibrsim {

// The DAE as the analysis sees it.
struct DaeView {
  int n = 0;
  std::vector<double> differential;  // 1 differential, 0 algebraic (IDA's id vector)
  // F(y, y') into r (n rows); false when it is not finite.
  std::function<bool(const double* y, const double* yp, double* r)> residual;
  // A readable account of the state (for error messages).
  std::function<std::string(const double* y)> describe;
  // The variables' names ("gfl.delta"), for the messages.
  std::vector<std::string> names;
  double time_s = -1.0;  // the instant, for NumericalError (< 0: none)
  // The structural pattern of ∂F/∂y + c·∂F/∂y' (per column, the rows a variable can enter; a
  // superset of the numerical one): what sparse_jacobians() groups its columns by.
  std::vector<std::vector<int>> pattern;
};

struct Linearisation {
  Eigen::MatrixXd a;           // Δx' = A·Δx, the differential variables in y's order
  std::vector<int> states;     // index in y of each state (row/column of A)
  std::vector<int> algebraic;  // index in y of each eliminated algebraic variable
  double gy_rcond = 0.0;       // reciprocal condition number estimate of J_zz (1 when empty)
};

// Throws NumericalError (kNoSolution) when J_zz (g_y) is singular — the algebraic variables are
// not determined by the states there — or E_xx is; IBRSIM_CHECK when the model is not
// semi-explicit; NumericalError when F is not finite near y0.
Linearisation linearise(const DaeView& dae, const std::vector<double>& y0,
                        const std::vector<double>& yp0);

// One eigenvalue λ of A with its right (v) and left (w, w·v = 1) eigenvectors.
struct Mode {
  std::complex<double> lambda;
  double frequency_hz = 0.0;     // |Im λ| / 2π
  double damping_ratio = 0.0;    // −Re λ / |λ|; 0 for a zero eigenvalue
  bool zero = false;             // |λ| below EigenAnalysis::zero_threshold: an integrator
  Eigen::VectorXcd right, left;  // ‖v‖ = 1, wᵀ·v = 1
  // The eigenvalue's condition number 1/|cos∠(w, v)|: 1 for a normal matrix, large (> 1e6) for
  // a nearly defective eigenvalue, whose participation factors mean little.
  double condition = 1.0;
  std::vector<double> participation;  // |v_k·w_k| / Σ_k |v_k·w_k|, per state k
};

// Eigenvalues below kZeroEigenvalue·max(1, ‖A‖₁) in modulus (1/s) are zero modes: a time
// constant beyond a thousand seconds for the paper's systems (‖A‖₁ ~ 10⁴), e.g. the common angle
// of a network without an infinite bus, or the PLL's double integrator where U_cq does not
// depend on δ_c (a bolted fault in front of the converter), which the differences' rounding
// splits into ±1e-4.
inline constexpr double kZeroEigenvalue = 1e-7;

struct EigenAnalysis {
  std::vector<Mode> modes;       // sorted: real part descending, then imaginary part descending
  double worst_condition = 1.0;  // the largest Mode::condition
  double zero_threshold = 0.0;   // 1/s
};

// Dense: Eigen's EigenSolver on A, and on Aᵀ for the left eigenvectors. Throws
// NumericalError when the eigen-solver does not converge.
EigenAnalysis eigen_analysis(const Eigen::MatrixXd& a);

// The indices of the least-damped modes: one per complex pair (Im λ > 0) and the real ones,
// zero modes left out, by damping ratio ascending (ties: real part descending); at most `k`.
std::vector<int> least_damped(const EigenAnalysis& e, int k);

// ---- Large systems (docs/MODEL.md §17, "Large systems") ------------------------------------

// J = ∂F/∂y and E = ∂F/∂y' at (y0, y0') as sparse matrices, by the same differences as
// linearise() (central, step 1e-6·max(1, |y_j|); unit steps in y') taken for a group of
// structurally orthogonal columns at once (a greedy colouring of dae.pattern's columns: no two
// in a group share a row), so that the cost is 2·groups + groups + 1 evaluations of F instead
// of 3n + 1, and every entry is the one the dense differences give, up to rounding.
struct SparseJacobians {
  Eigen::SparseMatrix<double> j, e;  // n × n, CSC
  std::vector<int> states, algebraic;
  int groups = 0;        // the colouring's column groups
  double j_norm1 = 0.0;  // ‖J‖₁
};

// IBRSIM_CHECK when dae.pattern is missing or the model is not semi-explicit; NumericalError as
// linearise() when F is not finite near y0.
SparseJacobians sparse_jacobians(const DaeView& dae, const std::vector<double>& y0,
                                 const std::vector<double>& yp0);

// A = −E_xx⁻¹·(J_xx − J_xz·J_zz⁻¹·J_zx) from the sparse Jacobians: J_zz factorised once by KLU
// (a sparse LU), one solve per state column, the product with the sparse J_xz, then E_xx
// (dense, nx × nx). Singular J_zz (KLU finds a zero pivot, or Hager's estimate of its
// reciprocal condition is below 1e-14) or E_xx: NumericalError (kNoSolution), as linearise().
Linearisation reduce_sparse(const DaeView& dae, const SparseJacobians& sj,
                            const std::vector<double>& y0);

// What reduce_sparse() checks without forming A (the shift-and-invert path): E_xx regular, g_y
// regular (NumericalError kNoSolution otherwise); returns g_y's reciprocal condition estimate.
double check_sparse_blocks(const DaeView& dae, const SparseJacobians& sj,
                           const std::vector<double>& y0);

// The eigenvalues of A nearest a shift σ, by shift-and-invert without forming A: the augmented
// sparse pencil M(σ) = J + σ·E, [[J_xx + σE_xx, J_xz], [J_zx, J_zz]], factorised once (complex
// KLU), gives (A − σI)⁻¹·v = x of M(σ)·[x; z] = [−E_xx·v; 0]; Spectra's Arnoldi iteration
// (GenEigsComplexShiftSolver: the operator Re{(A − σI)⁻¹}) finds the `k` eigenvalues nearest σ.
// Each is then refined with its right and left null vectors of M(λ) (inverse iteration: the
// right eigenvector x, the left w = E_xxᵀ·q_x of qᵀ·M(λ) = 0) and the two-sided Rayleigh
// quotient λ = −qᵀJu / qᵀEu; participation and condition as eigen_analysis(). A complex
// eigenvalue comes with its conjugate. Throws NumericalError when M(σ) is singular (σ an
// eigenvalue: move it) or the iteration does not converge.
struct ShiftInvertStats {
  int arnoldi_operations = 0;  // solves with M(σ) in Spectra's iteration
  int factorisations = 0;
};
EigenAnalysis eigen_near(const SparseJacobians& sj, std::complex<double> sigma, int k,
                         ShiftInvertStats* stats = nullptr);

// The least-damped modes of a large system: eigen_near() at each shift of `shifts` (k modes at
// each), the modes found merged (an eigenvalue found twice counted once). Modes far from every
// shift are not seen (docs/MODEL.md §17).
EigenAnalysis eigen_near_shifts(const SparseJacobians& sj,
                                const std::vector<std::complex<double>>& shifts, int k,
                                ShiftInvertStats* stats = nullptr);

}  // namespace ibrsim
