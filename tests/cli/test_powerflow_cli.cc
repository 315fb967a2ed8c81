// `ibrsim powerflow` as a user runs it: the tables, the JSON document, exit codes 2 and 3.
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_run.h"

namespace {

using namespace cli;

std::string case_file(const std::string& name) {
  return std::string("'") + IBRSIM_SOURCE_DIR + "/cases/matpower/" + name + ".m'";
}

TEST(PowerFlowCli, PrintsTablesWithTheCasesBusNumbers) {
  const auto r = ibrsim("powerflow " + case_file("case9"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("converged in 4 Newton iterations"), std::string::npos) << r.out;
  // Bus 2 (PV) and branch 8-2, as MATPOWER prints them.
  EXPECT_NE(r.out.find("      2  PV       1.02500    9.28001    163.000      6.654"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("      8       2       -163.000         9.178"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("losses 4.641 MW, 48.384 MVAr in series reactances, 140.544 MVAr"),
            std::string::npos)
      << r.out;
}

TEST(PowerFlowCli, JsonDocumentHasTheDocumentedKeys) {
  const auto r = ibrsim("powerflow " + case_file("case118") + " --json --flat-start --tol 1e-10");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["converged"].get<bool>());
  EXPECT_GE(j["iterations"].get<int>(), 3);
  EXPECT_LE(j["max_mismatch_pu"].get<double>(), 1e-10);
  ASSERT_EQ(j["buses"].size(), 118u);
  EXPECT_EQ(j["buses"][68]["id"], 69);  // the slack, at its set-point
  EXPECT_EQ(j["buses"][68]["type"], "slack");
  EXPECT_DOUBLE_EQ(j["buses"][68]["vm_pu"].get<double>(), 1.035);
  EXPECT_DOUBLE_EQ(j["buses"][68]["va_deg"].get<double>(), 30.0);
  ASSERT_EQ(j["generators"].size(), 54u);
  for (const auto& g : j["generators"]) {
    EXPECT_TRUE(g.contains("bus") && g.contains("p_mw") && g.contains("q_mvar"));
  }
  EXPECT_EQ(j["branches"].size(), 186u);
}

TEST(PowerFlowCli, QLimitsSwitchBusesAndSayWhich) {
  const auto r = ibrsim("powerflow " + case_file("case118") + " --json --q-limits");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_GE(j["q_limit_rounds"].get<int>(), 1);
  int at_limit = 0;
  for (const auto& g : j["generators"]) at_limit += g["at_q_limit"].get<bool>();
  EXPECT_GT(at_limit, 0);
  EXPECT_FALSE(j["notes"].empty());
}

TEST(PowerFlowCli, BadInputIsExitTwoWithFileAndLine) {
  const fs::path bad = temp_dir() / "short_row.m";
  {
    std::ofstream f(bad);
    f << "mpc.version = '2';\nmpc.baseMVA = 100;\nmpc.bus = [\n 1 3 0 0 0 0 1 1 0 230 1 1.1;\n];\n";
  }
  auto r = ibrsim("powerflow '" + bad.string() + "'");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("short_row.m:4: mpc.bus: mpc.bus needs at least 13 columns"),
            std::string::npos)
      << r.err;
  r = ibrsim("powerflow " + case_file("case9") + " --tol 0");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--tol: must be from 1e-13 to 1e-2 pu"), std::string::npos) << r.err;
  r = ibrsim("powerflow '" + std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/case1.toml'");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("expected a MATPOWER case file"), std::string::npos) << r.err;
  r = ibrsim("powerflow /nonexistent/case.m");
  EXPECT_EQ(r.code, 2);
}

TEST(PowerFlowCli, NoConvergenceIsExitThreeWithTheLargestMismatch) {
  // Two iterations are not enough for case9 from its flat data.
  const auto r = ibrsim("powerflow " + case_file("case9") + " --max-iter 2 --json");
  EXPECT_EQ(r.code, 3);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["converged"].get<bool>());
  EXPECT_NE(r.err.find("ibrsim: numerical failure: the power flow of"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no convergence in 2 iterations (largest mismatch"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find(" at bus "), std::string::npos) << r.err;
}

}  // namespace
