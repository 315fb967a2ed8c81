// Issue #27 (small-signal analysis), large systems: on the IEEE 118-bus case the least-damped
// modes by the buses' formulation (sparse Jacobian, sparse LU of g_y), by shift-and-invert
// (Spectra) with one shift and with the scan of shifts, all against the full dense solve of the
// ports' formulation (a different model of the same network: Kron-reduced, dense differences of
// the whole residual), to 1e-8; on the Polish 2383-bus case (327 classical machines) the 10
// least-damped modes by the dense solve against the scan of shifts (bench/ times them).
#include <algorithm>
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "io/scenario.h"
#include "studies/smallsignal.h"

namespace ibrsim {
namespace {

using Cx = std::complex<double>;

Scenario example(const std::string& name, const std::vector<std::string>& sets = {}) {
  return load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/" + name + ".toml", sets);
}

std::vector<Cx> least(const SmallSignalResult& r) {
  std::vector<Cx> out;
  for (int i : r.least) out.push_back(r.eigen.modes[static_cast<std::size_t>(i)].lambda);
  return out;
}

void expect_same_modes(const std::vector<Cx>& got, const std::vector<Cx>& want, double rel,
                       const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (std::size_t i = 0; i < want.size(); ++i)
    EXPECT_LT(std::abs(got[i] - want[i]), rel * std::abs(want[i]))
        << what << ": mode " << i << " " << got[i] << " against " << want[i];
}

TEST(SmallSignalLarge, Case118SparseAndShiftInvertAgreeWithTheDenseSolve) {
  SmallSignalOptions o;
  o.modes = 10;
  const SmallSignalResult ports =
      small_signal(example("case118_dynamic", {"simulation.rms_network=ports"}), o);
  ASSERT_EQ(ports.jacobian, "dense");
  ASSERT_EQ(ports.eigen_method, "dense");
  const std::vector<Cx> want = least(ports);
  ASSERT_EQ(want.size(), 10u);
  EXPECT_EQ(ports.states.size(), 108u);  // 54 machines: δ, ω

  const Scenario s = example("case118_dynamic");  // 118 buses: the buses' formulation
  const SmallSignalResult buses = small_signal(s, o);
  EXPECT_EQ(buses.jacobian, "sparse");
  EXPECT_EQ(buses.eigen_method, "dense");
  EXPECT_GT(buses.variables, ports.variables);  // every bus voltage a variable
  expect_same_modes(least(buses), want, 1e-8, "buses, dense eigenvalues");

  // One shift next to the least-damped mode: the 10 nearest are the 10 least damped here
  // (classical machines with D/H uniform: every mode at Re = −D/4H, ζ falls with frequency).
  SmallSignalOptions shift = o;
  shift.sigma = "-0.1+12j";
  const SmallSignalResult near = small_signal(s, shift);
  EXPECT_EQ(near.eigen_method, "shift_invert");
  EXPECT_EQ(near.eigen.modes.size(), 20u);  // 10 pairs
  expect_same_modes(least(near), want, 1e-8, "one shift");

  // The scan of shifts along the imaginary axis, as a system above dense_max_states takes it.
  SmallSignalOptions scan = o;
  scan.dense_max_states = 0;
  const SmallSignalResult scanned = small_signal(s, scan);
  EXPECT_EQ(scanned.eigen_method, "shift_invert");
  EXPECT_EQ(scanned.shifts.size(), kLeastDampedShiftsHz.size());
  expect_same_modes(least(scanned), want, 1e-8, "scan of shifts");

  // The dominant states of the least-damped mode are the same machine's.
  const Mode& mp = ports.eigen.modes[static_cast<std::size_t>(ports.least[0])];
  const Mode& mn = near.eigen.modes[static_cast<std::size_t>(near.least[0])];
  auto top = [](const Mode& m, const std::vector<SmallSignalState>& st) {
    const auto it = std::max_element(m.participation.begin(), m.participation.end());
    return st[static_cast<std::size_t>(it - m.participation.begin())].device;
  };
  EXPECT_EQ(top(mp, ports.states), top(mn, near.states));
}

TEST(SmallSignalLarge, Case2383wpTenLeastDampedModes) {
  SmallSignalOptions o;
  o.modes = 10;
  const Scenario s = example("case2383wp_dynamic");
  const SmallSignalResult dense = small_signal(s, o);
  EXPECT_EQ(dense.states.size(), 654u);  // 327 classical machines
  EXPECT_EQ(dense.eigen_method, "dense");
  EXPECT_EQ(dense.jacobian, "sparse");
  const std::vector<Cx> want = least(dense);
  ASSERT_EQ(want.size(), 10u);
  SmallSignalOptions scan = o;
  scan.dense_max_states = 0;
  const SmallSignalResult scanned = small_signal(s, scan);
  EXPECT_EQ(scanned.eigen_method, "shift_invert");
  expect_same_modes(least(scanned), want, 1e-8, "scan of shifts");
  // Stable pre-fault, the least-damped mode a local one near 2.8 Hz (ζ ≈ 0.0057).
  EXPECT_LT(want[0].real(), 0.0);
  EXPECT_NEAR(std::abs(want[0].imag()) / (2.0 * M_PI), 2.78, 0.05);
}

}  // namespace
}  // namespace ibrsim
