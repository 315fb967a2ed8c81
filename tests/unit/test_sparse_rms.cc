// Issue #25: the RMS engine's bus formulation (sim/bus_network.h, rms/network_rows.h,
// rms/sparse_jacobian.h): its rows against hand-computed values, its steady state and its
// Newton matrix against the ports' formulation and against differences of the whole model, and
// the two formulations' trajectories against each other.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "core/error.h"
#include "io/scenario.h"
#include "rms/network_rows.h"
#include "rms/rms_engine.h"
#include "rms/rms_model.h"
#include "rms/rms_setup.h"
#include "rms/sparse_jacobian.h"
#include "sim/bus_network.h"
#include "sim/device_set.h"
#include "sim/ports.h"
#include "sim/power_flow_init.h"
#include "sim/steady_state.h"

namespace ibrsim {
namespace {

// The scenario as a dynamic run starts from it (initialised from its power flow where it has
// one).
Scenario case_file(const std::string& file, const std::vector<std::string>& sets = {}) {
  const Scenario s = load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/" + file, sets);
  std::optional<Scenario> init;
  return dynamic_scenario(s, init, "simulate");
}

// A source E = 1.02∠5° behind z_s = j0.1 at bus a, a line z_l = 0.01 + j0.1 with b = 0.02 to
// bus b, a load z_d = 0.9 + j0.3 at b.
constexpr const char* kTwoBuses = R"(
[system]
s_base_mva = 100
u_base_kv = 20
f_hz = 50
[source.grid]
bus = "a"
u_pu = 1.02
angle_deg = 5.0
z_pu = [0.0, 0.1]
[branch.line]
from = "a"
to = "b"
z_pu = [0.01, 0.1]
b_pu = 0.02
[load.load]
bus = "b"
z_pu = [0.9, 0.3]
[simulation]
t_end_s = 0.1
)";

TEST(BusNetwork, RowsAreTheCurrentBalanceOverMaxOneYbb) {
  const Scenario s = parse_scenario(kTwoBuses, "two.toml");
  BusNetwork net(s);
  const BusTopology& top = net.pre_fault();
  const Complex e = std::polar(1.02, 5.0 * 3.14159265358979323846 / 180.0), zs(0.0, 0.1),
                zl(0.01, 0.1), zd(0.9, 0.3);
  const Complex yc(0.0, 0.01);  // half the line charging at each end
  const Complex yaa = 1.0 / zs + 1.0 / zl + yc, ybb = 1.0 / zl + yc + 1.0 / zd, yab = -1.0 / zl;
  const Complex va(1.01, -0.02), vb(0.97, -0.08), inj(0.3, -0.1);  // a device at b injects
  const double v[4] = {va.real(), va.imag(), vb.real(), vb.imag()};
  double r[2];
  bus_row(top, 0, v, 0.0, r);
  const Complex ra = (yaa * va + yab * vb - e / zs) / std::abs(yaa);
  EXPECT_NEAR(r[0], ra.real(), 1e-13);
  EXPECT_NEAR(r[1], ra.imag(), 1e-13);
  bus_row(top, 1, v, inj, r);
  const Complex rb = (yab * va + ybb * vb - inj) / std::abs(ybb);
  EXPECT_NEAR(r[0], rb.real(), 1e-13);
  EXPECT_NEAR(r[1], rb.imag(), 1e-13);
  // The open-circuit voltages: the divider E·(z_l ∥ …) in closed form.
  const Complex zb = 1.0 / (yc + 1.0 / zd);         // what bus b sees to ground
  const Complex za = 1.0 / (yc + 1.0 / (zl + zb));  // what bus a sees beyond the source
  const Complex va0 = e * za / (zs + za), vb0 = va0 * zb / (zl + zb);
  EXPECT_NEAR(std::abs(top.v_open[0] - va0), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(top.v_open[1] - vb0), 0.0, 1e-12);
}

TEST(BusNetwork, FixedBusesAndSingularNetworks) {
  // A bolted fault at b fixes it to 0 V; its row is V_b = 0.
  const Scenario s = parse_scenario(std::string(kTwoBuses) + R"(
[fault.f]
bus = "b"
z_pu = [0.0, 0.0]
start_s = 0.01
duration_s = 0.01
)",
                                    "two.toml");
  BusNetwork net(s);
  const BusTopology& on = net.topology({true});
  EXPECT_TRUE(on.fixed[1]);
  EXPECT_FALSE(on.fixed[0]);
  const double v[4] = {1.0, 0.0, 0.25, -0.5};
  double r[2];
  bus_row(on, 1, v, Complex(3.0, 4.0), r);  // the injection does not enter a fixed row
  EXPECT_EQ(r[0], 0.25);
  EXPECT_EQ(r[1], -0.5);
  EXPECT_EQ(std::abs(on.v_open[1]), 0.0);
  // An island floating without a path to a source or to ground (the scenario reader refuses
  // one; a network built in code reaches the formulation's own check).
  Scenario island = parse_scenario(kTwoBuses, "island.toml");
  const std::size_t c = island.network.add_bus("c"), d = island.network.add_bus("d");
  island.network.branches.push_back({"cd", c, d, Complex(0.0, 0.1)});
  BusNetwork net2(island);
  try {
    net2.pre_fault();
    ADD_FAILURE() << "a floating island was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("singular"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("island.toml"), std::string::npos) << e.what();
  }
}

TEST(BusNetwork, TheFormulationIsAKeyOfTheSimulation) {
  try {
    parse_scenario(std::string(kTwoBuses) + "rms_network = \"dense\"\n", "two.toml");
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("rms_network"), std::string::npos) << m;
    EXPECT_NE(m.find("buses"), std::string::npos) << m;
  }
  Scenario s = case_file("paper/case1.toml");
  EXPECT_FALSE(uses_bus_formulation(s));  // 2 buses: the ports
  s.simulation.rms_network = "buses";
  EXPECT_TRUE(uses_bus_formulation(s));
  EXPECT_TRUE(uses_bus_formulation(case_file("examples/case39_converters.toml")));  // 39 buses
}

// The steady state on every bus equals the one on the ports: every device's static unknowns and
// its bus voltage.
void expect_same_steady_state(const std::string& file) {
  const Scenario s = case_file(file);
  DeviceSet dp = make_devices(s), db = make_devices(s);
  PortNetwork ports(s, dp.buses());
  BusNetwork buses(s);
  const SteadyState sp = solve_steady_state(dp, ports), sb = solve_steady_state(db, buses);
  for (std::size_t i = 0; i < dp.all.size(); ++i) {
    const Complex vp = sp.v_node[ports.port_of_device(i)], vb = sb.v_node[dp.all[i]->bus()];
    EXPECT_NEAR(std::abs(vp - vb), 0.0, 1e-9) << file << ": " << dp.all[i]->name();
    ASSERT_EQ(sp.x[i].size(), sb.x[i].size());
    for (std::size_t k = 0; k < sp.x[i].size(); ++k)
      EXPECT_NEAR(sp.x[i][k], sb.x[i][k], 1e-8 * std::max(1.0, std::fabs(sp.x[i][k])))
          << file << ": " << dp.all[i]->name() << " unknown " << k;
  }
}

TEST(SparseRms, SteadyStateEqualsThePortsOne) {
  expect_same_steady_state("paper/case1.toml");
  expect_same_steady_state("paper/case3.toml");  // DC link, motor
  expect_same_steady_state("examples/three_converters_motors.toml");
  expect_same_steady_state("examples/line_trip.toml");
  expect_same_steady_state("paper/case4.toml");  // machines and exciters from the power flow
  expect_same_steady_state("examples/case39_converters.toml");
}

// The assembled J = ∂F/∂y + c·∂F/∂y' (Y exact, each device by its own differences) against
// central differences of the whole model's residual, at perturbed states, with and without the
// fault.
void expect_matrix_matches_differences(const std::string& file,
                                       const std::vector<std::string>& sets) {
  Scenario s = case_file(file, sets);
  s.simulation.rms_network = "buses";
  DeviceSet devices = make_devices(s);
  // As the engine sets it up: with negative-sequence sources, their rows too.
  RmsNetwork net = set_up_rms_network(s, devices);
  const auto& rows = static_cast<const BusRows&>(*net.rows);
  RmsModel model(s, devices, *net.rows, net.ss.v_node, net.negative.get());
  SparseBusJacobian jac(model, rows, 1e-8, 1e-10);
  const int n = model.size();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> jitter(-0.05, 0.05);
  const double cj = 37.0;
  for (int fault = 0; fault < 2; ++fault) {
    model.set_faults(std::vector<bool>(s.faults.size(), fault == 1));
    for (int trial = 0; trial < 3; ++trial) {
      std::vector<double> y = model.initial_y(), yp(n);
      for (int i = 0; i < n; ++i) {
        y[i] += jitter(rng) * std::max(0.05, std::fabs(y[i]));
        yp[i] = jitter(rng);
      }
      const Eigen::MatrixXd j = Eigen::MatrixXd(jac.matrix(0.0, cj, y.data(), yp.data()));
      std::vector<double> rp(n), rm(n);
      Eigen::MatrixXd diff(n, n);
      for (int c = 0; c < n; ++c) {
        const double h = 1e-6 * std::max(1.0, std::fabs(y[c]));
        std::vector<double> a = y, b = y, ap = yp, bp = yp;
        a[c] += h;
        b[c] -= h;
        ap[c] += cj * h;
        bp[c] -= cj * h;
        ASSERT_TRUE(model.residual(0.0, a.data(), ap.data(), rp.data()));
        ASSERT_TRUE(model.residual(0.0, b.data(), bp.data(), rm.data()));
        for (int r = 0; r < n; ++r) diff(r, c) = (rp[r] - rm[r]) / (2.0 * h);
      }
      // Entry by entry: 1e-4 of itself, or 1e-6 of the largest entry (the differences'
      // round-off; a wrong entry of 1e-3 of the largest is caught).
      const double scale = diff.cwiseAbs().maxCoeff();
      double worst = 0.0;
      int wr = 0, wc = 0;
      for (int c = 0; c < n; ++c)
        for (int r = 0; r < n; ++r) {
          const double e =
              std::fabs(diff(r, c) - j(r, c)) / (1e-4 * std::fabs(diff(r, c)) + 1e-6 * scale);
          if (e > worst) {
            worst = e;
            wr = r;
            wc = c;
          }
        }
      EXPECT_LT(worst, 1.0) << file << " fault " << fault << " trial " << trial << ": row " << wr
                            << " column " << wc << " differences " << diff(wr, wc) << " matrix "
                            << j(wr, wc);
    }
  }
}

TEST(SparseRms, MatrixMatchesDifferencesOfTheWholeModel) {
  expect_matrix_matches_differences("paper/case1.toml", {});
  expect_matrix_matches_differences("paper/case3.toml", {"converter.gfl.lvrt.strategy=decoupled"});
  expect_matrix_matches_differences("paper/case4.toml", {});  // machines, exciters, motors
  expect_matrix_matches_differences("examples/three_converters_motors.toml", {});
}

// With a converter that injects negative-sequence current (issue #26): its V2 unknowns' rows, its
// I2 chained into them and into the unbalanced fault's bus rows. Case 1's circuit with an a-g,
// b-c and b-c-g fault at the load bus, and the 9-bus Case 5 network (machines) with its a-g
// fault; vde4120 and ieee2800.
TEST(SparseRms, MatrixMatchesDifferencesWithNegativeSequenceSources) {
  for (const char* type : {"ag", "bc", "bcg"})
    expect_matrix_matches_differences(
        "examples/case1_slg.toml",
        {std::string("fault.f1.type=") + type, "converter.gfl.lvrt.negative_sequence=vde4120"});
  expect_matrix_matches_differences(
      "examples/case1_slg.toml",
      {"converter.gfl.lvrt.negative_sequence=ieee2800", "converter.gfl.lvrt.strategy=decoupled"});
  expect_matrix_matches_differences("examples/case5_slg.toml",
                                    {"converter.gfl.lvrt.negative_sequence=vde4120"});
  // An open conductor (the break's injection pair at both ends of its branch, the V2 rows on
  // both ends' voltages), one pole and two.
  for (const char* type : {"open_a", "open_bc"})
    for (const char* law : {"vde4120", "ieee2800"})
      expect_matrix_matches_differences(
          "examples/case1_open_a.toml",
          {std::string("fault.f1.type=") + type,
           std::string("converter.gfl.lvrt.negative_sequence=") + law});
}

// The two formulations integrate the same DAE with negative-sequence sources: the 9-bus Case 5
// network with its a-g fault and vde4120 (measured: δ_c change 2e-5°, U2 5e-8).
TEST(SparseRms, NegativeSequenceSourcesAgreeWithThePortsFormulation) {
  Scenario s =
      case_file("examples/case5_slg.toml", {"converter.gfl.lvrt.negative_sequence=vde4120"});
  s.simulation.rms_network = "ports";
  const SimulationResult dense = simulate_rms(s);
  s.simulation.rms_network = "buses";
  const SimulationResult sparse = simulate_rms(s);
  ASSERT_EQ(dense.series.rows.size(), sparse.series.rows.size());
  for (const char* m :
       {"delta_change_on_fault_deg", "u1_on_fault_pu", "u2_on_fault_pu", "max_i2_pu"})
    EXPECT_NEAR(dense.summary[m].get<double>(), sparse.summary[m].get<double>(), 1e-3) << m;
  double worst_i2 = 0.0;
  for (const char* c : {"gfl.i2_pu", "gfl.u2_pu", "g1.i2_pu"})
    for (std::size_t k = 0; k < dense.series.rows.size(); ++k)
      worst_i2 = std::max(worst_i2, std::fabs(dense.series.rows[k][dense.series.col(c)] -
                                              sparse.series.rows[k][sparse.series.col(c)]));
  EXPECT_LT(worst_i2, 1e-5);
  EXPECT_GT(dense.summary["max_i2_pu"].get<double>(), 0.1);  // the source is at work
}

// The two formulations integrate the same DAE: on case300 (69 classical machines, a fault)
// every machine angle agrees within 0.01° over 3 s at the default tolerances (measured: 7e-4°).
TEST(SparseRms, Case300AnglesAgreeWithThePortsFormulation) {
  Scenario s = case_file("examples/case300_dynamic.toml");
  s.simulation.rms_network = "ports";
  const SimulationResult dense = simulate_rms(s);
  s.simulation.rms_network = "buses";
  const SimulationResult sparse = simulate_rms(s);
  ASSERT_EQ(dense.series.rows.size(), sparse.series.rows.size());
  int angles = 0;
  double worst = 0.0;
  for (std::size_t c = 0; c < dense.series.columns.size(); ++c) {
    const std::string& name = dense.series.columns[c];
    if (name.size() < 10 || name.substr(name.size() - 10) != ".delta_deg") continue;
    ++angles;
    const std::size_t cs = sparse.series.col(name);
    for (std::size_t k = 0; k < dense.series.rows.size(); ++k)
      worst = std::max(worst, std::fabs(dense.series.rows[k][c] - sparse.series.rows[k][cs]));
  }
  EXPECT_EQ(angles, 69);
  EXPECT_LT(worst, 0.01);
  EXPECT_EQ(dense.summary["synchronism"], sparse.summary["synchronism"]);
}

// A network without devices has no ports: the RMS engine solves it on its buses (all algebraic:
// the fault's instants and the network's voltages), and refuses "ports" with the key. (It exited
// 3 with "out of memory (SUNDenseMatrix)".)
TEST(SparseRms, ANetworkWithoutDevicesRunsOnItsBuses) {
  Scenario s = parse_scenario(std::string(kTwoBuses) + R"(
[fault.f]
bus = "b"
z_pu = [0.0, 0.05]
start_s = 0.03
duration_s = 0.03
)",
                              "passive.toml");
  s.simulation.t_end_s = 0.1;
  EXPECT_TRUE(uses_bus_formulation(s));
  const SimulationResult r = simulate_rms(s);
  EXPECT_GT(r.steps, 0);
  EXPECT_EQ(r.series.rows.size(), 101u);
  s.simulation.rms_network = "ports";
  try {
    simulate_rms(s);
    ADD_FAILURE() << "ports accepted without devices";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("simulation.rms_network"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ibrsim
