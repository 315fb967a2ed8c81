// Issue #27 (small-signal analysis): the eigenvalues of the RMS model's linearisation against
// closed forms (the ideal converter's PLL on a Thevenin source, a classical machine on an
// infinite bus) and against the time domain (the dominant mode fitted by a matrix pencil from a
// small disturbance simulated by the RMS engine); the frozen state of `--at t=` against the RMS
// engine's run; the on-fault equilibria of the paper's nearby fault (none: δ_c moves) and of a
// remote one.
#include <algorithm>
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "analysis/pll_plane.h"
#include "common.h"
#include "core/complex.h"
#include "core/error.h"
#include "devices/gfl_converter/ideal_converter.h"
#include "io/scenario.h"
#include "network/thevenin.h"
#include "rms/rms_engine.h"
#include "studies/analyze.h"
#include "studies/smallsignal.h"

namespace ibrsim {
namespace {

using namespace test_support;
using Cx = std::complex<double>;

// The roots of s² + b·s + c = 0, the one with Im ≥ 0 first.
std::pair<Cx, Cx> quadratic_roots(double b, double c) {
  const Cx d = std::sqrt(Cx(b * b - 4.0 * c, 0.0));
  Cx s1 = (-b + d) / 2.0, s2 = (-b - d) / 2.0;
  if (s1.imag() < s2.imag()) std::swap(s1, s2);
  return {s1, s2};
}

// ---- Closed forms ---------------------------------------------------------------------------

// The ideal converter (no inner dynamics, eq. 13) at a bus with a Thevenin source U_g∠0 behind
// Z, its current the references (LVRT off), in the PLL frame I = k·(i_d + j·i_q) (system pu,
// k = S_c/S_b). In the PLL frame the PCC voltage is
//   U_c·e^{−jδ} = U_g·e^{−jδ} + Z·k·(i_d + j·i_q),
// so U_cq = −U_g·sin δ + Im(Z·k·I_dq) and ∂U_cq/∂δ = −U_g·cos δ = −u_gd, with u_gd the Thevenin
// voltage's component along the PLL's d axis. The PLL (eq. 1, K_p in rad/s per pu, K_i in
// rad/s² per pu, SPEC.md §3: no further scaling) δ' = K_p·U_cq + x_i, x_i' = K_i·U_cq gives,
// linearised, Δδ' = −K_p·u_gd·Δδ + Δx_i, Δx_i' = −K_i·u_gd·Δδ: s² + K_p·u_gd·s + K_i·u_gd = 0.
// The steady state has θ_v = 0: U_cq = 0, sin δ0 = Im(Z·k·I_dq)/U_g.
TEST(SmallSignalReference, IdealConverterPllOnATheveninSource) {
  const double ug = 1.05, kp = 30.0, ki = 900.0, k = 120.0 / 100.0;
  const Cx z(0.02, 0.25), idq(0.8, -0.1);
  const Scenario s = parse_scenario(R"(
[system]
s_base_mva = 100
u_base_kv = 230
f_hz = 60
[source.grid]
bus = "pcc"
u_pu = 1.05
z_pu = [0.02, 0.25]
[converter.gfl]
bus = "pcc"
s_mva = 120
i_max_pu = 1.0
i_d_ref_pu = 0.8
i_q_ref_pu = -0.1
pll = { kp = 30.0, ki = 900.0 }
lvrt = { strategy = "traditional", u_low_pu = 0.9, k_q = 1.5 }
dynamics = { measurement_tau_s = 0.0, current_tau_s = 0.0, delay_s = 0.0 }
[simulation]
t_end_s = 1.0
)",
                                    "ideal_pll.toml");
  const SmallSignalResult r = small_signal(s, {});
  ASSERT_TRUE(r.equilibrium);
  ASSERT_EQ(r.states.size(), 2u);  // δ_c and the PLL integrator: the rest is algebraic
  const double delta0 = std::asin((z * k * idq).imag() / ug);
  const double ugd = ug * std::cos(delta0);
  EXPECT_NEAR(r.states[0].value, delta0, 1e-9);
  const auto [s1, s2] = quadratic_roots(kp * ugd, ki * ugd);
  ASSERT_EQ(r.eigen.modes.size(), 2u);
  EXPECT_LT(std::abs(r.eigen.modes[0].lambda - s1), 1e-6 * std::abs(s1))
      << r.eigen.modes[0].lambda << " vs " << s1;
  EXPECT_LT(std::abs(r.eigen.modes[1].lambda - s2), 1e-6 * std::abs(s2));
  EXPECT_NEAR(r.eigen.modes[0].damping_ratio, kp * ugd / (2.0 * std::sqrt(ki * ugd)), 1e-6);
  // Both states take part in the PLL mode.
  EXPECT_GT(r.eigen.modes[0].participation[0], 0.2);
  EXPECT_GT(r.eigen.modes[0].participation[1], 0.2);
}

// A classical machine (H = 4 s, x'_d = 0.2, D = 1.5) delivering P = 0.8 at |V| = 1 through
// X = 0.4 to an infinite bus 1∠0 (all on the machine's 100 MVA base, the system's). With
// E′∠δ behind x′_d, T_e = E′·V∞·sin δ / (x′_d + X) and the swing equations
// δ' = ω0·(ω − 1), 2H·ω' = T_m − T_e − D·(ω − 1), linearised at δ0:
//   s² + (D/2H)·s + ω0·K_s/(2H) = 0,   K_s = ∂T_e/∂δ = E′·V∞·cos δ0 / (x′_d + X);
// with D = 0 the pair ±jω_n, ω_n = √(ω0·K_s/(2H)). E′ from the terminal: θ = asin(P·X/(V·V∞)),
// I = (V∠θ − 1)/(jX), E′ = V∠θ + j·x′_d·I.
std::string smib(double d_pu) {
  return fmt::format(R"(
[system]
s_base_mva = 100
u_base_kv = 230
f_hz = 60
[source.inf]
bus = "inf"
u_pu = 1.0
z_pu = [0.0, 0.0]
[branch.l1]
from = "g"
to = "inf"
z_pu = [0.0, 0.4]
[machine.g1]
bus = "g"
model = "classical"
s_mva = 100
h_s = 4.0
d_pu = {}
xd1_pu = 0.2
p_mw = 80
v_pu = 1.0
[simulation]
t_end_s = 1.0
)",
                     d_pu);
}

TEST(SmallSignalReference, ClassicalMachineOnAnInfiniteBus) {
  const double x = 0.4, xd1 = 0.2, h = 4.0, p = 0.8, w0 = 2.0 * kPi * 60.0;
  const double theta = std::asin(p * x);
  const Cx vt = std::polar(1.0, theta), i = (vt - 1.0) / Cx(0.0, x);
  const Cx e = vt + Cx(0.0, xd1) * i;
  const double ks = std::abs(e) * std::cos(std::arg(e)) / (xd1 + x);
  for (const double d : {0.0, 1.5}) {
    const SmallSignalResult r = small_signal(parse_scenario(smib(d), "smib.toml"), {});
    ASSERT_TRUE(r.equilibrium);
    ASSERT_EQ(r.eigen.modes.size(), 2u) << d;
    const auto [s1, s2] = quadratic_roots(d / (2.0 * h), w0 * ks / (2.0 * h));
    if (d == 0.0) {
      EXPECT_NEAR(s1.imag(), std::sqrt(w0 * ks / (2.0 * h)), 1e-12);
    }
    EXPECT_LT(std::abs(r.eigen.modes[0].lambda - s1), 1e-6 * std::abs(s1))
        << "D = " << d << ": " << r.eigen.modes[0].lambda << " vs " << s1;
    EXPECT_LT(std::abs(r.eigen.modes[1].lambda - s2), 1e-6 * std::abs(s2));
    EXPECT_EQ(r.states[0].name, "g1.delta");
  }
}

// The IEEE DC1A exciter of a two-axis machine at an infinite bus (V_t fixed, so the machine's
// fluxes do not feed back to the exciter): its modes are the poles of the exciter's own loop,
// the regulator K_A/(1 + s·T_A) driving the exciter 1/(K_E′ + s·T_E) with the rate feedback
// s·K_F/(1 + s·T_F), i.e. the roots of
//   (1 + s·T_A)·(K_E′ + s·T_E)·(1 + s·T_F) + K_A·K_F·s = 0,
// K_E′ = d[(K_E + S_E(E_fd))·E_fd]/dE_fd = K_E + A·e^{B·E_fd0}·(1 + B·E_fd0) with the
// saturation S_E = A·e^{B·E_fd} at the operating point's E_fd0. The 9-bus data (ieee9.md).
TEST(SmallSignalReference, Dc1aExciterModesArePolesOfItsTransferFunction) {
  const std::string text = R"(
[system]
s_base_mva = 100
u_base_kv = 230
f_hz = 60
[source.inf]
bus = "inf"
u_pu = 1.0
z_pu = [0.0, 0.0]
[machine.g1]
bus = "inf"
model = "two_axis"
s_mva = 100
h_s = 6.4
d_pu = 0.0
xd_pu = 0.8958
xq_pu = 0.8645
xd1_pu = 0.1198
xq1_pu = 0.1969
td01_s = 6.0
tq01_s = 0.535
p_mw = 80
v_pu = 1.0
exciter = { k_a = 20.0, t_a_s = 0.2, k_e = 1.0, t_e_s = 0.314, k_f = 0.063, t_f_s = 0.35, se_a = 0.0039, se_b = 1.555 }
[simulation]
t_end_s = 1.0
)";
  const double ka = 20.0, ta = 0.2, ke = 1.0, te = 0.314, kf = 0.063, tf = 0.35, a = 0.0039,
               b = 1.555;
  const SmallSignalResult r = small_signal(parse_scenario(text, "dc1a.toml"), {});
  ASSERT_TRUE(r.equilibrium);
  double e0 = 0.0;
  std::vector<std::size_t> exciter;
  for (std::size_t k = 0; k < r.states.size(); ++k) {
    if (r.states[k].variable == "e_fd") e0 = r.states[k].value;
    if (r.states[k].variable == "v_r" || r.states[k].variable == "e_fd" ||
        r.states[k].variable == "r_f")
      exciter.push_back(k);
  }
  ASSERT_EQ(exciter.size(), 3u);
  ASSERT_GT(e0, 1.0);  // loaded: the saturation matters (S_E·E_fd ≈ 0.03)
  const double kep = ke + a * std::exp(b * e0) * (1.0 + b * e0);
  // (1 + s·T_A)(K_E′ + s·T_E)(1 + s·T_F) + K_A·K_F·s = c3·s³ + c2·s² + c1·s + c0.
  const double c3 = ta * te * tf, c2 = ta * te + ta * kep * tf + te * tf,
               c1 = ta * kep + te + kep * tf + ka * kf, c0 = kep;
  Eigen::Matrix3d companion;
  companion << -c2 / c3, -c1 / c3, -c0 / c3, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0;
  const Eigen::Vector3cd poles = Eigen::EigenSolver<Eigen::Matrix3d>(companion).eigenvalues();
  for (int i = 0; i < 3; ++i) {
    const Cx p = poles(i);
    const Mode* best = nullptr;
    for (const Mode& m : r.eigen.modes)
      if (!best || std::abs(m.lambda - p) < std::abs(best->lambda - p)) best = &m;
    ASSERT_NE(best, nullptr);
    EXPECT_LT(std::abs(best->lambda - p), 1e-6 * std::abs(p)) << best->lambda << " vs " << p;
    // The exciter's own mode: its three states carry all of its participation.
    double share = 0.0;
    for (std::size_t k : exciter) share += best->participation[k];
    EXPECT_GT(share, 0.999) << p;
  }
}

// ---- Against the time domain ------------------------------------------------------------------

// The matrix pencil method (Hua & Sarkar 1990) on uniform samples y_k = Σ_i a_i·z_i^k: the
// Hankel matrix of the samples, its M dominant right singular vectors V, and the eigenvalues of
// pinv(V₁)·V₂ (V without its last / first row) are the z_i; s_i = ln(z_i)/Δt. Returns the poles
// with their amplitudes (least squares on the samples).
struct Pole {
  Cx s, amplitude;
};
std::vector<Pole> matrix_pencil(const std::vector<double>& y, double dt, int order) {
  const int n = static_cast<int>(y.size()), l = n / 2;
  Eigen::MatrixXd hank(n - l, l + 1);
  for (int i = 0; i < n - l; ++i)
    for (int j = 0; j <= l; ++j) hank(i, j) = y[static_cast<std::size_t>(i + j)];
  const Eigen::BDCSVD<Eigen::MatrixXd> svd(hank, Eigen::ComputeThinV);
  const Eigen::MatrixXd v = svd.matrixV().leftCols(order);  // (l+1) × M
  const Eigen::MatrixXd v1 = v.topRows(l), v2 = v.bottomRows(l);
  const Eigen::MatrixXd pencil = v1.completeOrthogonalDecomposition().pseudoInverse() * v2;
  // V = Z·C with Z the Vandermonde columns (z_i^j), so V₂ = V₁·C⁻¹·diag(z)·C.
  const Eigen::ComplexEigenSolver<Eigen::MatrixXcd> es(pencil.cast<Cx>());
  const Eigen::VectorXcd zs = es.eigenvalues();
  // Amplitudes: y_k ≈ Σ a_i·z_i^k.
  Eigen::MatrixXcd vander(n, order);
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < order; ++i) vander(k, i) = std::pow(zs(i), k);
  Eigen::VectorXcd rhs(n);
  for (int k = 0; k < n; ++k) rhs(k) = y[static_cast<std::size_t>(k)];
  const Eigen::VectorXcd amp = vander.colPivHouseholderQr().solve(rhs);
  std::vector<Pole> out;
  for (int i = 0; i < order; ++i) out.push_back({std::log(zs(i)) / dt, amp(i)});
  return out;
}

// A small disturbance of Case 1: a high-impedance fault (j10 pu at the load bus, a dip of
// about 1 %, far from LVRT) for 5 ms; after it clears, the free response of the pre-fault
// equilibrium, whose dominant oscillation in ω_c is fitted and compared with the least-damped
// eigenvalue: frequency and damping ratio within 1 %.
struct Fitted {
  double frequency_hz, damping_ratio;
};
Fitted fit_dominant(const SimulationResult& r, const std::string& column, double from_s,
                    double to_s, int order) {
  const auto t = r.series.column("t_s"), x = r.series.column(column);
  std::vector<double> y;
  double dt = 0.0, t_prev = -1.0;
  for (std::size_t k = 0; k < t.size(); ++k)
    if (t[k] >= from_s - 1e-12 && t[k] <= to_s + 1e-12) {
      y.push_back(x[k]);
      if (t_prev >= 0.0) dt = t[k] - t_prev;
      t_prev = t[k];
    }
  const std::vector<Pole> poles = matrix_pencil(y, dt, order);
  const Pole* best = nullptr;
  for (const Pole& p : poles)
    if (p.s.imag() > 0.5 && (!best || std::abs(p.amplitude) > std::abs(best->amplitude))) best = &p;
  if (!best) return {0.0, 0.0};
  return {best->s.imag() / (2.0 * kPi), -best->s.real() / std::abs(best->s)};
}

TEST(SmallSignalReference, Case1DominantModeMatchesTheTimeDomain) {
  const std::vector<std::string> sets = {
      "fault.f1.z_ohm=[0.0, 5290.0]", "fault.f1.start_s=0.1",          "fault.f1.duration_s=0.005",
      "simulation.t_end_s=0.8",       "simulation.rtol=1e-9",          "simulation.atol=1e-11",
      "simulation.max_step_s=0.0005", "simulation.output_step_s=0.001"};
  const Scenario s = paper("case1", sets);
  const SmallSignalResult lin = small_signal(s, {});
  ASSERT_TRUE(lin.equilibrium);
  ASSERT_FALSE(lin.least.empty());
  const Mode& m = lin.eigen.modes[static_cast<std::size_t>(lin.least.front())];
  const SimulationResult run = simulate_rms(s, {});
  // Stays far from LVRT: a small-signal disturbance.
  EXPECT_GT(min_between(run, "u_pu", 0.0, 0.8), 1.0);
  EXPECT_EQ(run.summary["synchronism"], "kept");
  const Fitted f = fit_dominant(run, "gfl.omega_rad_s", 0.13, 0.7, 6);
  EXPECT_NEAR(f.frequency_hz, m.frequency_hz, 0.01 * m.frequency_hz)
      << "eigenvalue " << m.lambda << ", fitted " << f.frequency_hz << " Hz zeta "
      << f.damping_ratio;
  EXPECT_NEAR(f.damping_ratio, m.damping_ratio, 0.01 * m.damping_ratio);
}

// The 9-bus Case 5 (two two-axis machines with DC1A exciters and the converter): a j10 pu fault
// at bus 8 for 5 ms, then 8 s of free response; the dominant oscillation of g3's speed (its
// electromechanical mode against g1, 1.607 Hz, ζ = 0.0358, the least-damped mode) fitted by the
// matrix pencil agrees with the eigenvalue within 1 % in frequency and damping. The buses'
// formulation of the same network (sparse Jacobian) gives the same eigenvalue to 1e-8.
TEST(SmallSignalReference, Case5DominantModeMatchesTheTimeDomain) {
  const std::vector<std::string> sets = {
      "fault.f1.z_ohm=[0.0, 5290.0]", "fault.f1.start_s=0.1",          "fault.f1.duration_s=0.005",
      "simulation.t_end_s=8.0",       "simulation.rtol=1e-9",          "simulation.atol=1e-11",
      "simulation.max_step_s=0.001",  "simulation.output_step_s=0.005"};
  const Scenario s = paper("case5", sets);
  const SmallSignalResult lin = small_signal(s, {});
  ASSERT_TRUE(lin.equilibrium);
  ASSERT_FALSE(lin.least.empty());
  const Mode& m = lin.eigen.modes[static_cast<std::size_t>(lin.least.front())];
  EXPECT_NEAR(m.frequency_hz, 1.607, 0.01);  // g3 against g1
  std::vector<std::string> bus_sets = sets;
  bus_sets.push_back("simulation.rms_network=buses");
  const SmallSignalResult sparse = small_signal(paper("case5", bus_sets), {});
  EXPECT_EQ(sparse.jacobian, "sparse");
  const Mode& ms = sparse.eigen.modes[static_cast<std::size_t>(sparse.least.front())];
  EXPECT_LT(std::abs(ms.lambda - m.lambda), 1e-8 * std::abs(m.lambda));
  const SimulationResult run = simulate_rms(s, {});
  EXPECT_GT(min_between(run, "u_pu", 0.0, 8.0), 0.95);  // far from LVRT: a small disturbance
  EXPECT_EQ(run.summary["synchronism"], "kept");
  const Fitted f = fit_dominant(run, "g3.speed_pu", 0.2, 6.0, 8);
  EXPECT_NEAR(f.frequency_hz, m.frequency_hz, 0.01 * m.frequency_hz)
      << "eigenvalue " << m.lambda << ", fitted " << f.frequency_hz << " Hz zeta "
      << f.damping_ratio;
  EXPECT_NEAR(f.damping_ratio, m.damping_ratio, 0.01 * m.damping_ratio);
}

// ---- Operating points ---------------------------------------------------------------------

// `--at t=`: the frozen state of the study's own integration equals the RMS engine's run to the
// same instant (the study compares them itself; here the numbers are checked), during the
// fault, with the LVRT mode of that instant in force, and it is not called an equilibrium.
TEST(SmallSignalReference, FrozenStateMatchesTheRmsEngine) {
  const Scenario s = paper("case1");
  SmallSignalOptions o;
  o.at = "t=0.2";
  const SmallSignalResult r = small_signal(s, o);
  EXPECT_FALSE(r.equilibrium);
  EXPECT_NE(r.equilibrium_note.find("not an equilibrium"), std::string::npos);
  ASSERT_GE(r.engine_check_difference, 0.0);
  EXPECT_LT(r.engine_check_difference, 1e-3) << r.engine_check_channel;
  ASSERT_FALSE(r.devices.empty());
  bool lvrt = false;
  for (const auto& [name, on] : r.devices.at(0).modes)
    if (name == "lvrt_active") lvrt = on;
  EXPECT_TRUE(lvrt);  // 0.1 s into the bolted fault
  // The state's own rate is reported: δ_c moves on this fault.
  EXPECT_GT(r.max_state_derivative, 1.0);
}

// The paper's Case 1 fault (bolted, at the load bus: a nearby fault) leaves the converter a
// Thevenin voltage of zero, so U_cq = Im(Z·k·I_dq) does not depend on δ_c and cannot vanish:
// no on-fault equilibrium, δ_c moves for ever, as `analyze` predicts (a non-zero on-fault U_cq
// and a δ_c trend), for both laws. A remote fault (j0.19 pu, 100 Ω, at the load bus) leaves an
// equilibrium in LVRT, for both laws (the decoupled rotation is the identity at θ_v = 0).
bool mode_on(const SmallSignalResult& r, const std::string& mode) {
  for (const auto& [name, on] : r.devices.at(0).modes)
    if (name == mode) return on;
  return false;
}

TEST(SmallSignalReference, OnFaultEquilibriaOfANearbyAndARemoteFault) {
  SmallSignalOptions o;
  o.at = "on_fault";
  for (const char* law : {"traditional", "decoupled"}) {
    const std::string strategy = std::string("converter.gfl.lvrt.strategy=") + law;
    {
      const Scenario s = paper("case1", {strategy});
      const SmallSignalResult r = small_signal(s, o);
      EXPECT_FALSE(r.equilibrium) << law;
      EXPECT_TRUE(r.eigen.modes.empty());
      EXPECT_NE(r.equilibrium_note.find("gfl.pll_integrator"), std::string::npos)
          << r.equilibrium_note;
      const AnalysisResult a = analyze(s, AnalyzeOptions{});
      EXPECT_GT(std::fabs(a.report["fault"]["u_cq_on_fault_pu"].get<double>()), 0.01);
    }
    {
      const Scenario s = paper("case1", {strategy, "fault.f1.z_ohm=[0.0, 100.0]"});
      const SmallSignalResult r = small_signal(s, o);
      ASSERT_TRUE(r.equilibrium) << law << ": " << r.equilibrium_note;
      EXPECT_LT(r.max_state_derivative, 1e-6);
      EXPECT_TRUE(mode_on(r, "lvrt_active")) << law;
      EXPECT_EQ(mode_on(r, "decoupled_active"), std::string(law) == "decoupled");
      ASSERT_FALSE(r.least.empty());
      EXPECT_LT(r.eigen.modes[static_cast<std::size_t>(r.least.front())].lambda.real(), 0.0);
    }
  }
}

// The same two faults by the domain code's planar model (analysis/pll_plane.h: the ideal
// converter of eq. 13 in the (δ_c, x_i) plane, here with the faulted network's Thevenin
// equivalent and the law in force on fault) against `smallsignal --at on_fault`: a stable
// on-fault equilibrium exists in the plane exactly when the small-signal study finds one, for
// both laws, and the angles agree (the inner lags move the dynamics, not the equilibria).
TEST(SmallSignalReference, OnFaultEquilibriaMatchTheDomainCodesPlane) {
  SmallSignalOptions o;
  o.at = "on_fault";
  for (const char* law : {"traditional", "decoupled"}) {
    for (const char* zf : {"fault.f1.z_ohm=[0.0, 0.0]", "fault.f1.z_ohm=[0.0, 100.0]"}) {
      const std::string what = std::string(law) + " " + zf;
      const Scenario s = paper("case1", {std::string("converter.gfl.lvrt.strategy=") + law, zf});
      const SmallSignalResult r = small_signal(s, o);
      const GflConverterParams& c = s.converters.front();
      const double k = c.s_mva / s.base.s_base_mva;
      const IdealConverter pre{thevenin_at(s.network, c.bus), k, c.refs, c.lvrt};
      const std::vector<EquilibriumPoint> p0 = aligned_points(pre);
      ASSERT_FALSE(p0.empty()) << what;
      const IdealConverter on{thevenin_at(s.network, c.bus, {s.faults.front().as_shunt()}), k,
                              c.refs, c.lvrt};
      const PllPlane plane(on, c.pll, p0.front().delta_rad, p0.front().u_pu);
      std::vector<PlaneEquilibrium> stable;
      for (const PlaneEquilibrium& e : plane.equilibria())
        if (e.stable) stable.push_back(e);
      EXPECT_EQ(r.equilibrium, !stable.empty()) << what << ": " << r.equilibrium_note;
      if (r.equilibrium && !stable.empty()) {
        double got = 0.0;
        for (const SmallSignalState& st : r.states)
          if (st.name == "gfl.delta") got = rad_to_deg(st.value);
        double best = 1e9;
        for (const PlaneEquilibrium& e : stable)
          best = std::min(best, std::fabs(std::remainder(got - rad_to_deg(e.delta_rad), 360.0)));
        EXPECT_LT(best, 0.05) << what;
      }
    }
  }
}

// The ideal converter with the decoupled law on the bolted fault: the algebraic equations have
// no solution (eq. 11), which is the answer, not a failure.
TEST(SmallSignalReference, IdealDecoupledConverterHasNoOnFaultEquilibrium) {
  SmallSignalOptions o;
  o.at = "on_fault";
  const SmallSignalResult r = small_signal(
      paper("case1",
            {"converter.gfl.lvrt.strategy=decoupled", "converter.gfl.dynamics.measurement_tau_s=0",
             "converter.gfl.dynamics.current_tau_s=0", "converter.gfl.dynamics.delay_s=0"}),
      o);
  EXPECT_FALSE(r.equilibrium);
  EXPECT_NE(r.equilibrium_note.find("eq. 11"), std::string::npos) << r.equilibrium_note;
}

}  // namespace
}  // namespace ibrsim
