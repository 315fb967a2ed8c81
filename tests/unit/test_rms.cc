// Unit tests of the RMS engine's building blocks.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <random>
#include <vector>

#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <Eigen/Dense>

#include "io/scenario.h"
#include "rms/dense_lu.h"
#include "rms/network_rows.h"
#include "rms/rms_model.h"
#include "rms/rms_setup.h"
#include "rms/serial_ops.h"
#include "sim/device_set.h"
#include "sim/ports.h"
#include "sim/steady_state.h"

namespace ibrsim {
namespace {

struct Sundials {
  SUNContext ctx = nullptr;
  Sundials() { SUNContext_Create(nullptr, &ctx); }
  ~Sundials() { SUNContext_Free(&ctx); }
};

TEST(DenseLu, SolvesANonsymmetricSystemThatNeedsPivoting) {
  Sundials s;
  const int n = 3;
  // a(0,0) = 0 forces a row exchange. Solution of A x = b by hand: x = (1, 2, 3).
  const double a[3][3] = {{0.0, 2.0, 1.0}, {1.0, 1.0, 1.0}, {4.0, -1.0, 2.0}};
  const double x_true[3] = {1.0, 2.0, 3.0};
  SUNMatrix m = SUNDenseMatrix(n, n, s.ctx);
  N_Vector b = N_VNew_Serial(n, s.ctx), x = N_VNew_Serial(n, s.ctx);
  for (int i = 0; i < n; ++i) {
    double bi = 0.0;
    for (int j = 0; j < n; ++j) {
      SM_ELEMENT_D(m, i, j) = a[i][j];
      bi += a[i][j] * x_true[j];
    }
    NV_Ith_S(b, i) = bi;  // (7, 6, 8)
  }
  SUNLinearSolver ls = make_dense_lu_solver(n, s.ctx);
  ASSERT_EQ(SUNLinSolGetType(ls), SUNLINEARSOLVER_DIRECT);
  ASSERT_EQ(SUNLinSolInitialize(ls), SUNLS_SUCCESS);
  ASSERT_EQ(SUNLinSolSetup(ls, m), SUNLS_SUCCESS);
  ASSERT_EQ(SUNLinSolSolve(ls, m, x, b, 0.0), SUNLS_SUCCESS);
  for (int i = 0; i < n; ++i) EXPECT_NEAR(NV_Ith_S(x, i), x_true[i], 1e-14);
  SUNLinSolFree(ls);
  N_VDestroy(x);
  N_VDestroy(b);
  SUNMatDestroy(m);
}

TEST(DenseLu, ReportsASingularMatrixAsARecoverableFailure) {
  Sundials s;
  const int n = 2;
  SUNMatrix m = SUNDenseMatrix(n, n, s.ctx);
  SM_ELEMENT_D(m, 0, 0) = 1.0;
  SM_ELEMENT_D(m, 0, 1) = 2.0;
  SM_ELEMENT_D(m, 1, 0) = 2.0;
  SM_ELEMENT_D(m, 1, 1) = 4.0;  // rank 1
  SUNLinearSolver ls = make_dense_lu_solver(n, s.ctx);
  // A positive flag: IDA retries with a smaller step instead of giving up.
  EXPECT_GT(SUNLinSolSetup(ls, m), 0);
  EXPECT_EQ(SUNLinSolLastFlag(ls), 2);
  SUNLinSolFree(ls);
  SUNMatDestroy(m);
}

// The compiled vector operations (rms/serial_ops.h) against SUNDIALS's own: the same operation
// on the same data, one set of vectors with the library's operations and one with ours, every
// result compared bit for bit; every special case of the coefficients (±1, equal, opposite, 0)
// and of aliasing (an output that is an input) taken.
class SerialOps : public ::testing::Test {
 protected:
  static constexpr int kLen = 13, kVecs = 8;
  Sundials s;
  std::vector<N_Vector> ref, ours;
  std::mt19937_64 rng{20261216};

  void SetUp() override {
    for (int k = 0; k < kVecs; ++k) {
      ref.push_back(N_VNew_Serial(kLen, s.ctx));
      ours.push_back(N_VNew_Serial(kLen, s.ctx));
      N_VEnableFusedOps_Serial(ref.back(), SUNTRUE);
      N_VEnableFusedOps_Serial(ours.back(), SUNTRUE);
      use_compiled_serial_ops(ours.back());
    }
  }
  void TearDown() override {
    for (auto* v : ref) N_VDestroy(v);
    for (auto* v : ours) N_VDestroy(v);
  }
  // Fresh random data, the same in both sets; vector kVecs − 1 a 0/1 mask (IDA's id).
  void fill() {
    std::uniform_real_distribution<double> u(-3.0, 3.0);
    for (int k = 0; k < kVecs; ++k)
      for (int i = 0; i < kLen; ++i) {
        const double x = k == kVecs - 1 ? static_cast<double>(rng() & 1) : u(rng);
        NV_Ith_S(ref[k], i) = x;
        NV_Ith_S(ours[k], i) = x;
      }
  }
  // Runs op on both sets from the same data; the returned numbers and every vector must agree.
  void check(const std::function<std::vector<double>(std::vector<N_Vector>&)>& op,
             const std::string& what) {
    fill();
    const std::vector<double> r = op(ref), o = op(ours);
    ASSERT_EQ(r.size(), o.size()) << what;
    if (!r.empty()) {  // (an empty vector's data() may be null, which memcmp must not see)
      EXPECT_EQ(std::memcmp(r.data(), o.data(), r.size() * sizeof(double)), 0) << what;
    }
    for (int k = 0; k < kVecs; ++k)
      EXPECT_EQ(std::memcmp(N_VGetArrayPointer(ref[k]), N_VGetArrayPointer(ours[k]),
                            kLen * sizeof(double)),
                0)
          << what << ", vector " << k;
  }
};

TEST_F(SerialOps, GiveSundialsResultsBitForBit) {
  ASSERT_NE(ours[0]->ops->nvlinearsum, ref[0]->ops->nvlinearsum);  // replaced, not compared
  ASSERT_NE(ours[0]->ops->nvlinearcombination, ref[0]->ops->nvlinearcombination);
  const double coef[] = {1.0, -1.0, 0.3, -0.3, 2.5, 0.0};
  using V = std::vector<N_Vector>;
  const int m = kVecs - 1;  // the mask's index
  for (double a : coef) {
    for (double b : coef) {
      const std::string ab = "a = " + std::to_string(a) + ", b = " + std::to_string(b);
      for (int z : {2, 0, 1})  // distinct, z = x, z = y
        check(
            [&](V& v) {
              N_VLinearSum(a, v[0], b, v[1], v[z]);
              return std::vector<double>{};
            },
            "N_VLinearSum " + ab + ", z " + std::to_string(z));
      // Arrays of three pairs: Z distinct, Z = X, Z = Y.
      for (int mode = 0; mode < 3; ++mode)
        check(
            [&](V& v) {
              N_Vector X[] = {v[0], v[1], v[2]}, Y[] = {v[3], v[4], v[5]};
              N_Vector Zs[] = {v[6], v[6], v[6]};  // only used when distinct: one output
              N_Vector* Z = mode == 1 ? X : mode == 2 ? Y : Zs;
              const int nvec = mode == 0 ? 1 : 3;
              return std::vector<double>{
                  static_cast<double>(N_VLinearSumVectorArray(nvec, a, X, b, Y, Z))};
            },
            "N_VLinearSumVectorArray " + ab + ", mode " + std::to_string(mode));
    }
    const std::string ca = "c = " + std::to_string(a);
    for (int z : {1, 0})
      check(
          [&](V& v) {
            N_VScale(a, v[0], v[z]);
            return std::vector<double>{};
          },
          "N_VScale " + ca + ", z " + std::to_string(z));
    check(
        [&](V& v) {
          N_VConst(a, v[0]);
          return std::vector<double>{};
        },
        "N_VConst " + ca);
    check(
        [&](V& v) {
          N_VAddConst(v[0], a, v[1]);
          return std::vector<double>{};
        },
        "N_VAddConst " + ca);
    // Linear combinations of 1 to 6 vectors: z distinct or the first, c_0 = a.
    for (int nvec = 1; nvec <= 6; ++nvec)
      for (bool first : {false, true})
        check(
            [&](V& v) {
              double c[6] = {a, 0.7, -1.0, 1.0, 2.5, -0.3};
              N_Vector X[6] = {v[0], v[1], v[2], v[3], v[4], v[5]};
              return std::vector<double>{
                  static_cast<double>(N_VLinearCombination(nvec, c, X, first ? v[0] : v[6]))};
            },
            "N_VLinearCombination " + ca + ", nvec " + std::to_string(nvec) +
                (first ? ", z = X0" : ""));
  }
  check(
      [&](V& v) {
        N_VProd(v[0], v[1], v[2]);
        return std::vector<double>{};
      },
      "N_VProd");
  check(
      [&](V& v) {
        N_VDiv(v[0], v[1], v[2]);
        return std::vector<double>{};
      },
      "N_VDiv");
  check(
      [&](V& v) {
        N_VAbs(v[0], v[1]);
        return std::vector<double>{};
      },
      "N_VAbs");
  check(
      [&](V& v) {
        N_VInv(v[0], v[1]);
        return std::vector<double>{};
      },
      "N_VInv");
  check([&](V& v) { return std::vector<double>{N_VWrmsNorm(v[0], v[1])}; }, "N_VWrmsNorm");
  check([&](V& v) { return std::vector<double>{N_VWrmsNormMask(v[0], v[1], v[m])}; },
        "N_VWrmsNormMask");
  check([&](V& v) { return std::vector<double>{N_VWSqrSumLocal(v[0], v[1])}; }, "N_VWSqrSumLocal");
  check([&](V& v) { return std::vector<double>{N_VWSqrSumMaskLocal(v[0], v[1], v[m])}; },
        "N_VWSqrSumMaskLocal");
  for (int nvec : {1, 3})
    for (bool same : {false, true}) {
      const std::string k = ", nvec " + std::to_string(nvec) + (same ? ", in place" : "");
      check(
          [&](V& v) {
            double a[3] = {0.7, 1.0, -2.5};
            N_Vector Y[] = {v[1], v[2], v[3]}, Z[] = {v[4], v[5], v[6]};
            return std::vector<double>{
                static_cast<double>(N_VScaleAddMulti(nvec, a, v[0], Y, same ? Y : Z))};
          },
          "N_VScaleAddMulti" + k);
      check(
          [&](V& v) {
            double c[3] = {0.7, 1.0, -2.5};
            N_Vector X[] = {v[1], v[2], v[3]}, Z[] = {v[4], v[5], v[6]};
            return std::vector<double>{
                static_cast<double>(N_VScaleVectorArray(nvec, c, X, same ? X : Z))};
          },
          "N_VScaleVectorArray" + k);
      check(
          [&](V& v) {
            N_Vector X[] = {v[1], v[2], v[3]}, W[] = {v[4], v[5], v[6]};
            double nrm[3] = {};
            const int f = same ? N_VWrmsNormMaskVectorArray(nvec, X, W, v[m], nrm)
                               : N_VWrmsNormVectorArray(nvec, X, W, nrm);
            return std::vector<double>{static_cast<double>(f), nrm[0], nrm[1], nrm[2]};
          },
          (same ? "N_VWrmsNormMaskVectorArray" : "N_VWrmsNormVectorArray") + k);
      check(
          [&](V& v) {
            N_Vector Z[] = {v[1], v[2], v[3]};
            return std::vector<double>{static_cast<double>(N_VConstVectorArray(nvec, 0.25, Z))};
          },
          "N_VConstVectorArray" + k);
    }
  // A norm of zeros is zero (SUNDIALS's root of a non-positive sum).
  N_VConst(0.0, ours[0]);
  EXPECT_EQ(N_VWrmsNorm(ours[0], ours[1]), 0.0);
}

TEST(SerialOpsDense, ZeroClearsEveryEntry) {
  Sundials s;
  SUNMatrix a = SUNDenseMatrix(3, 4, s.ctx);
  use_compiled_dense_ops(a);
  for (sunindextype k = 0; k < SM_LDATA_D(a); ++k) SM_DATA_D(a)[k] = 1.0 + static_cast<double>(k);
  ASSERT_EQ(SUNMatZero(a), SUNMAT_SUCCESS);
  for (sunindextype k = 0; k < SM_LDATA_D(a); ++k) EXPECT_EQ(SM_DATA_D(a)[k], 0.0) << k;
  SUNMatDestroy(a);
}

// Every entry of the numerical Jacobian ∂F/∂y + ∂F/∂y' (one column at a time) must be in the
// model's structural pattern, in every LVRT mode, with and without the fault, at perturbed
// states: the grouped-difference Jacobian of the engine relies on it.
// Both network formulations (rms/network_rows.h).
void expect_model_pattern_covers_jacobian(const Scenario& s, DeviceSet& devices, RmsModel& model,
                                          const std::string& file);

void expect_pattern_covers_jacobian(const std::string& file, const std::vector<std::string>& sets,
                                    bool buses) {
  const Scenario s = load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/" + file, sets);
  DeviceSet devices = make_devices(s);
  PortNetwork ports(s, devices.buses());
  BusNetwork bus_net(s);
  PortRows port_rows(ports);
  BusRows bus_rows(bus_net, devices.buses());
  const SteadyState ss =
      buses ? solve_steady_state(devices, bus_net) : solve_steady_state(devices, ports);
  RmsModel model(s, devices, buses ? static_cast<NetworkRows&>(bus_rows) : port_rows, ss.v_node);
  expect_model_pattern_covers_jacobian(s, devices, model, file);
}

void expect_model_pattern_covers_jacobian(const Scenario& s, DeviceSet& devices, RmsModel& model,
                                          const std::string& file) {
  const int n = model.size();
  const auto rows_of = model.jacobian_pattern();
  ASSERT_EQ(static_cast<int>(rows_of.size()), n);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.2, 0.2);
  for (int fault = 0; fault < 2; ++fault) {
    model.set_faults(std::vector<bool>(s.faults.size(), fault == 1));
    for (int mode = 0; mode < 3; ++mode) {
      for (std::size_t c = 0; c < devices.converters.size(); ++c) {
        LvrtLogic& lg = devices.converters[c]->logic();
        lg = LvrtLogic{};
        if (mode >= 1) enter_lvrt(lg, 0.0);
        if (mode == 2) activate_decoupled(lg, s.converters[c].lvrt);
      }
      for (int trial = 0; trial < 5; ++trial) {
        std::vector<double> y = model.initial_y(), yp(n);
        for (int i = 0; i < n; ++i) {
          y[i] += jitter(rng) * std::max(0.05, std::fabs(y[i]));
          yp[i] = jitter(rng);
        }
        std::vector<double> r0(n), r1(n);
        ASSERT_TRUE(model.residual(0.0, y.data(), yp.data(), r0.data()));
        for (int j = 0; j < n; ++j) {
          std::vector<double> yj = y, ypj = yp;
          const double h = 1e-6 * std::max(1.0, std::fabs(y[j]));
          yj[j] += h;
          ypj[j] += h;  // c = 1: the y' coefficient enters the same entry
          ASSERT_TRUE(model.residual(0.0, yj.data(), ypj.data(), r1.data()));
          for (int i = 0; i < n; ++i) {
            if (std::fabs(r1[i] - r0[i]) <= 1e-12 * std::max(1.0, std::fabs(r0[i]))) continue;
            EXPECT_TRUE(std::binary_search(rows_of[j].begin(), rows_of[j].end(), i))
                << file << ": residual " << i << " depends on variable " << j << " (fault " << fault
                << ", mode " << mode << ")";
          }
        }
      }
    }
  }
}

// With a negative-sequence source (rms/negative_sequence_rows.h): its V2 rows, the fault's
// injection and the limit's coupling of both sequences' commands, for three fault kinds, both
// priorities, with and without the DC link (which sees both sequences' power).
TEST(RmsModel, JacobianPatternCoversTheNegativeSequenceRows) {
  for (const char* type : {"ag", "bc", "bcg"})
    for (const auto priority : {CurrentPriority::kPositive, CurrentPriority::kProportional})
      for (const bool dc : {false, true}) {
        const std::string file = "examples/case1_slg.toml";
        Scenario s = load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/" + file,
                                   {std::string("fault.f1.type=") + type});
        NegativeSequenceParams& ns = s.converters.at(0).lvrt.negative_sequence;
        ns.law = NegativeSequenceLaw::kIeee2800;
        ns.k2 = 1.5;
        ns.angle_deg = 95.0;
        ns.priority = priority;
        s.converters.at(0).dc_link.enabled = dc;
        DeviceSet devices = make_devices(s);
        RmsNetwork net = set_up_rms_network(s, devices);
        ASSERT_NE(net.negative, nullptr);
        RmsModel model(s, devices, *net.rows, net.ss.v_node, net.negative.get());
        expect_model_pattern_covers_jacobian(s, devices, model,
                                             file + " " + type + (dc ? " dc" : ""));
      }
}

// An open conductor with a negative-sequence source: the injection pair at the branch's two
// ends and the V2 rows on their voltages.
TEST(RmsModel, JacobianPatternCoversAnOpenConductorWithASource) {
  for (const char* type : {"open_a", "open_bc"}) {
    const std::string file = "examples/case1_open_a.toml";
    const Scenario s = load_scenario(
        std::string(IBRSIM_SOURCE_DIR) + "/cases/" + file,
        {std::string("fault.f1.type=") + type, "converter.gfl.lvrt.negative_sequence=vde4120"});
    DeviceSet devices = make_devices(s);
    RmsNetwork net = set_up_rms_network(s, devices);
    ASSERT_NE(net.negative, nullptr);
    RmsModel model(s, devices, *net.rows, net.ss.v_node, net.negative.get());
    expect_model_pattern_covers_jacobian(s, devices, model, file + " " + type);
  }
}

TEST(RmsModel, JacobianPatternCoversEveryDependency) {
  for (const bool buses : {false, true}) {
    expect_pattern_covers_jacobian("paper/case1.toml", {}, buses);
    expect_pattern_covers_jacobian("paper/case1.toml", {"converter.gfl.lvrt.strategy=decoupled"},
                                   buses);
    // No measurement filter, no delay, no current lag: the algebraic forms of the lags.
    expect_pattern_covers_jacobian(
        "paper/case2.toml",
        {"converter.gfl.dynamics.measurement_tau_s=0", "converter.gfl.dynamics.delay_s=0",
         "converter.gfl.dynamics.current_tau_s=0"},
        buses);
    // DC link and the third-order motor; and the first-order motor.
    expect_pattern_covers_jacobian("paper/case3.toml", {"converter.gfl.lvrt.strategy=decoupled"},
                                   buses);
    expect_pattern_covers_jacobian("paper/case3.toml", {"motor.im.model=first_order"}, buses);
    // Several converters and motors on several ports: the network rows couple them all.
    expect_pattern_covers_jacobian("examples/three_converters_motors.toml", {}, buses);
    expect_pattern_covers_jacobian("examples/three_converters_motors.toml",
                                   {"motor.m1.model=first_order"}, buses);
  }
}

}  // namespace
}  // namespace ibrsim

namespace ibrsim {
namespace {

// Issue #24: a numerical failure's hint names only what the scenario has (a network without
// converters was told about "an ideal converter with the decoupled law").
TEST(RmsModel, TheNoSolutionHintNamesOnlyWhatTheScenarioHas) {
  const Scenario motors = parse_scenario(R"(
[system]
s_base_mva = 100
u_base_kv = 230
f_hz = 60
[source.grid]
bus = "a"
u_pu = 1.0
z_pu = [0.0, 0.1]
[branch.l]
from = "a"
to = "b"
z_pu = [0.01, 0.1]
[motor.im]
bus = "b"
s_mva = 50
p_mw = 30
)",
                                         "motors.toml");
  EXPECT_EQ(no_solution_hint(make_devices(motors)), "");
  const std::string case1 = std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/case1.toml";
  EXPECT_EQ(no_solution_hint(make_devices(load_scenario(case1))), "");  // inner dynamics
  const std::vector<std::string> ideal = {"converter.gfl.dynamics.measurement_tau_s=0",
                                          "converter.gfl.dynamics.current_tau_s=0",
                                          "converter.gfl.dynamics.delay_s=0"};
  EXPECT_NE(no_solution_hint(make_devices(load_scenario(case1, ideal))).find("ideal converter's"),
            std::string::npos);
  std::vector<std::string> decoupled = ideal;
  decoupled.push_back("converter.gfl.lvrt.strategy=decoupled");
  EXPECT_NE(no_solution_hint(make_devices(load_scenario(case1, decoupled)))
                .find("an ideal converter with the decoupled law"),
            std::string::npos);
}

}  // namespace
}  // namespace ibrsim
