// Issue #26 (unbalanced faults), its first part: `[fault.NAME] type` and `z_ground_pu` read and
// validated, run by the EMT engine, and refused with the reason (exit 2) by the RMS engine and
// every phasor analysis that sees a fault as a balanced shunt.
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli/cli_run.h"

namespace {

using namespace cli;

std::string out_dir(const std::string& name) {
  std::string quoted = "'";
  quoted += (temp_dir() / name).string();
  quoted += '\'';
  return quoted;
}

TEST(UnbalancedFaultsCli, AnUnknownTypeIsRefusedWithTheKeyAndTheAllowedValues) {
  const CliRun r = ibrsim("simulate " + paper("case1") +
                          " --engine emt --set fault.f1.type=lg --out " + out_dir("unknown"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("fault.f1.type"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("abc, ag, bg, cg, ab, bc, ca, abg, bcg, cag"), std::string::npos) << r.err;
}

TEST(UnbalancedFaultsCli, ANegativeGroundResistanceIsRefused) {
  const CliRun r = ibrsim("simulate " + paper("case1") +
                          " --engine emt --set fault.f1.type=ag --set 'fault.f1.z_ground_pu=[-0.1, "
                          "0.0]' --out " +
                          out_dir("negative"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("fault.f1.z_ground_pu"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("non-negative resistance"), std::string::npos) << r.err;
}

TEST(UnbalancedFaultsCli, ALineToLineFaultHasNoGroundImpedance) {
  const CliRun r = ibrsim("simulate " + paper("case1") +
                          " --engine emt --set fault.f1.type=bc --set 'fault.f1.z_ground_ohm=[5, "
                          "0]' --out " +
                          out_dir("ll_ground"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("fault.f1.z_ground_ohm"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("does not touch ground"), std::string::npos) << r.err;
}

TEST(UnbalancedFaultsCli, TheRmsEngineAndThePhasorAnalysesRefuseAnUnbalancedFault) {
  const std::string set = " --set fault.f1.type=bcg";
  const std::string why = "balanced faults only until the sequence networks land (issue #26)";
  for (const std::string& cmd :
       {"simulate " + paper("case1") + set + " --out " + out_dir("rms"),
        "analyze " + paper("case1") + set, "domain " + paper("case1") + set,
        "cct " + paper("case1") + set,
        "export " + paper("case1") + set +
            " --set converter.gfl.emt_model=ideal_current_source -o " + out_dir("x.cir")}) {
    const CliRun r = ibrsim(cmd);
    EXPECT_EQ(r.code, 2) << cmd << "\n" << r.err;
    EXPECT_NE(r.err.find("fault.f1.type"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(why), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("two-lines-to-ground"), std::string::npos) << r.err;
  }
}

TEST(UnbalancedFaultsCli, TheEmtEngineRunsEveryTypeAndInterruptsIt) {
  for (const std::string type : {"ag", "bc", "ca", "bcg", "cag"}) {
    const std::string name = "emt_" + type, dir = out_dir(name);
    const CliRun r =
        ibrsim("simulate " + paper("case1") + " --engine emt --set fault.f1.type=" + type +
               " --set 'fault.f1.z_ground_pu=[0.0, 0.0]' --out " + dir);
    ASSERT_EQ(r.code, 0) << type << "\n" << r.err;
    const auto summary =
        nlohmann::json::parse(slurp(temp_dir() / (std::string("emt_") + type) / "summary.json"));
    // Interrupted at current zeros after the clearing command (0.25 s): within a cycle (a
    // phase's current shifts when another phase has opened before it), not the ten cycles after
    // which a current without a zero is forced open.
    const double t = summary["faults"]["f1"]["interrupted_s"].get<double>();
    EXPECT_GT(t, 0.25) << type;
    EXPECT_LT(t, 0.25 + 1.0 / 60.0) << type;
    EXPECT_TRUE(summary["warnings"].empty()) << summary["warnings"];
  }
}

TEST(UnbalancedFaultsCli, TheDefaultTypeIsTheThreePhaseFault) {
  const CliRun a = ibrsim("simulate " + paper("case1") + " --engine emt --out " + out_dir("def"));
  const CliRun b = ibrsim("simulate " + paper("case1") +
                          " --engine emt --set fault.f1.type=abc --out " + out_dir("abc"));
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_EQ(slurp(temp_dir() / "def" / "timeseries.csv"),
            slurp(temp_dir() / "abc" / "timeseries.csv"));
}

}  // namespace
