// The paper's directional claims (Section V) as regression tests on cases/paper/, RMS engine,
// with the calibrated inner dynamics of the case files. Tolerances are stated per test.
#include <cmath>
#include <optional>

#include <gtest/gtest.h>

#include "common.h"
#include "rms/rms_engine.h"

namespace ibrsim {
namespace {

using namespace test_support;

SimulationResult run(const std::string& name, const std::vector<std::string>& sets = {}) {
  return simulate_rms(paper(name, sets));
}

TEST(PaperCase1, DeltaFallsAndTraditionalOvervoltageIsWorse) {
  const auto trad = run("case1");
  const auto dec = run("case1", {"converter.gfl.lvrt.strategy=decoupled"});
  // Fig. 13: δ_c falls during the nearby fault (eq. 1 with U_cq < 0), by tens of degrees.
  EXPECT_LT(metric(trad, "delta_change_on_fault_deg"), -10.0);
  EXPECT_LT(metric(dec, "delta_change_on_fault_deg"), -10.0);
  // Post-clearing overvoltage and reactive peak are higher under the traditional law.
  EXPECT_GT(metric(trad, "max_voltage_pu_post"), metric(dec, "max_voltage_pu_post"));
  EXPECT_GT(metric(trad, "max_q_mvar_post"), metric(dec, "max_q_mvar_post"));
  // Both strategies overshoot 1.1 pu after clearing (the inner delays, Section V-A).
  EXPECT_GT(metric(dec, "max_voltage_pu_post"), 1.1);
  EXPECT_EQ(trad.summary["synchronism"], "kept");
  EXPECT_EQ(dec.summary["synchronism"], "kept");
}

TEST(PaperCase2, DeltaRisesAndTraditionalRecoversLater) {
  // Fig. 14: δ_c rises during the remote fault (traditional law on the fault: U_cq > 0), under
  // both readings of Table II (SPEC.md §7).
  for (const char* kp : {"200", "20"}) {
    const auto trad = run("case2", {std::string("converter.gfl.pll.kp=") + kp});
    EXPECT_GT(metric(trad, "delta_change_on_fault_deg"), 10.0) << kp;
  }
  // The recovery: with the Fig. 12 reading (K_p = 20) the voltage comes back within 5 % of its
  // pre-fault value later (or never) under the traditional law. With K_p = 200 the traditional
  // PLL turns about two full turns during the fault and re-locks, so the claim is not made for
  // that reading (docs/VALIDATION.md).
  const auto trad = run("case2", {"converter.gfl.pll.kp=20"});
  const auto dec =
      run("case2", {"converter.gfl.pll.kp=20", "converter.gfl.lvrt.strategy=decoupled"});
  const auto ts = settle_time(trad, 0.244, 0.05), ds = settle_time(dec, 0.244, 0.05);
  ASSERT_TRUE(ds.has_value());
  if (ts) {
    EXPECT_GT(*ts, *ds);
  }
  EXPECT_EQ(dec.summary["synchronism"], "kept");
}

TEST(PaperCase3, NegativePowerAtRecoveryAndHigherDcPeakUnderTraditional) {
  const auto trad = run("case3");
  const auto dec = run("case3", {"converter.gfl.lvrt.strategy=decoupled"});
  const double clearing = 0.1 + 0.180;
  // Fig. 15: P_c is negative at the start of the recovery under the traditional law.
  EXPECT_LT(min_between(trad, "p_mw", clearing, clearing + 0.05), 0.0);
  // The DC-link peak is higher under the traditional law.
  EXPECT_GT(metric(trad, "max_udc_pu"), metric(dec, "max_udc_pu"));
  // The recovery starts from a higher voltage under the decoupled law (paper: 166 kV vs 100 kV).
  EXPECT_GT(metric(dec, "min_voltage_pu_post"), metric(trad, "min_voltage_pu_post"));
}

TEST(Convergence, HalvingTheStepsChangesNoMetricByMoreThanHalfAPercent) {
  for (const char* name : {"case1", "case3"}) {
    for (const char* strategy : {"traditional", "decoupled"}) {
      const std::string st = std::string("converter.gfl.lvrt.strategy=") + strategy;
      const auto a = run(name, {st});
      const auto b =
          run(name, {st, "simulation.output_step_s=0.0005", "simulation.max_step_s=0.0005"});
      for (const char* key : {"max_voltage_pu_post", "min_voltage_pu_post", "max_q_mvar_post",
                              "min_q_mvar_post", "min_p_mw_post", "q_zero_time_s",
                              "delta_change_on_fault_deg", "recovery_time_s", "max_udc_pu"}) {
        if (a.summary[key].is_null() || b.summary[key].is_null()) {
          EXPECT_EQ(a.summary[key].is_null(), b.summary[key].is_null()) << name << " " << key;
          continue;
        }
        const double va = a.summary[key].get<double>(), vb = b.summary[key].get<double>();
        EXPECT_LE(std::fabs(va - vb), 0.005 * std::max(std::fabs(va), 1e-3))
            << name << " " << strategy << " " << key << ": " << va << " vs " << vb;
      }
      EXPECT_EQ(a.summary["synchronism"], b.summary["synchronism"]);
    }
  }
}

}  // namespace
}  // namespace ibrsim
