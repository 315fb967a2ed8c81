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

std::string example(const std::string& name) {
  return std::string("'") + IBRSIM_SOURCE_DIR + "/cases/examples/" + name + ".toml'";
}

TEST(PowerFlowCli, AScenarioOnACaseWithSetAndItsOwnOptions) {
  auto r = ibrsim("powerflow " + example("case9_powerflow") + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["q_limits"].get<bool>());  // the scenario's [powerflow]
  EXPECT_EQ(j["tolerance_pu"].get<double>(), 1e-10);
  EXPECT_EQ(j["buses"][4]["pd_mw"].get<double>(), 100.0);
  EXPECT_TRUE(j["generators"][2]["at_q_limit"].get<bool>());
  EXPECT_DOUBLE_EQ(j["generators"][2]["q_mvar"].get<double>(), -5.0);
  // --set and a flag given on the command line win.
  r = ibrsim("powerflow " + example("case9_powerflow") +
             " --json --set network.load_scale=1.5 --set network.bus.5.pd_mw=90 --tol 1e-6");
  ASSERT_EQ(r.code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["tolerance_pu"].get<double>(), 1e-6);
  EXPECT_EQ(j["buses"][4]["pd_mw"].get<double>(), 90.0);
  EXPECT_EQ(j["buses"][6]["pd_mw"].get<double>(), 150.0);
  // --set has nothing to act on in a case file.
  r = ibrsim("powerflow " + case_file("case9") + " --set network.load_scale=2");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--set applies to scenario files"), std::string::npos) << r.err;
  r = ibrsim("powerflow " + example("case9_powerflow") + " --set network.bus.99.pd_mw=1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--set network.bus.99.pd_mw=1: network.bus.99: the case has no bus 99"),
            std::string::npos)
      << r.err;
}

TEST(PowerFlowCli, DynamicCommandsRefuseAPowerFlowScenario) {
  for (const char* cmd : {"simulate", "analyze", "cct", "domain"}) {
    const auto r = ibrsim(std::string(cmd) + " " + example("case9_powerflow"));
    EXPECT_EQ(r.code, 2) << cmd;
    std::string expected = "`";  // appended, not `+`: GCC 12's -Wrestrict misfires on `+`
    expected += cmd;
    expected += "` needs a dynamic model of every generator";
    EXPECT_NE(r.err.find(expected), std::string::npos) << cmd << ": " << r.err;
  }
}

TEST(PowerFlowCli, LoadMarginSweepEndsInRowsBeyondTheNose) {
  const fs::path out = temp_dir() / "load_margin";
  const auto r = ibrsim("sweep '" + std::string(IBRSIM_SOURCE_DIR) +
                        "/cases/studies/case9_load_margin.toml' --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string table = slurp(out / "results.csv");
  EXPECT_EQ(table.rfind("point,network.load_scale,iterations,max_mismatch_pu,min_vm_pu,"
                        "min_vm_bus,max_vm_pu,max_vm_bus,loss_mw,slack_p_mw,gens_at_q_limit,"
                        "status,message,run_time_s\n",
                        0),
            0u)
      << table;
  EXPECT_NE(table.find("\n0,1,"), std::string::npos);
  EXPECT_NE(table.find(",ok,"), std::string::npos);
  EXPECT_NE(table.find(",numerical_error,the power flow of"), std::string::npos);
  // The lowest voltage falls as the load grows (rows 0 and 10: scale 1 and 2).
  auto min_vm = [&](int point) {
    std::string key = "\n";
    key += std::to_string(point);
    key += ',';
    const auto at = table.find(key);
    std::stringstream row(table.substr(at + 1, table.find('\n', at + 1) - at - 1));
    std::string field;
    for (int k = 0; k < 5; ++k) std::getline(row, field, ',');
    return std::stod(field);
  };
  EXPECT_LT(min_vm(10), min_vm(0) - 0.05);
}

}  // namespace
