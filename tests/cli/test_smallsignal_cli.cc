// Issue #27 (`ibrsim smallsignal`): the command as a user runs it. The JSON document has the
// keys the issue names and agrees with the table; bad input (an unknown --at, a time outside
// the run, an operating point that needs a fault on a scenario without one, an unknown fault, a
// scenario with no dynamic state) is exit 2 with the reason; no on-fault equilibrium is a result
// (exit 0, "equilibrium": false and why); output that cannot be written is exit 4.
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli/cli_run.h"

namespace {

using cli::ibrsim;
using cli::paper;

nlohmann::json smallsignal_json(const std::string& args) {
  const cli::CliRun r = ibrsim("smallsignal " + args + " --json");
  EXPECT_EQ(r.code, 0) << r.err;
  return nlohmann::json::parse(r.out);
}

TEST(SmallSignalCli, JsonHasTheIssuesKeys) {
  const nlohmann::json j = smallsignal_json(paper("case1"));
  EXPECT_EQ(j["operating_point"]["at"], "pre_fault");
  EXPECT_EQ(j["equilibrium"], true);
  EXPECT_EQ(j["stable"], true);
  ASSERT_EQ(j["states"].size(), 10u);  // Case 1's converter: 10 states, 2 port voltages
  EXPECT_EQ(j["states"][0]["name"], "gfl.delta");
  EXPECT_EQ(j["states"][0]["unit"], "rad");
  ASSERT_EQ(j["eigenvalues"].size(), 10u);
  for (const auto& e : j["eigenvalues"])
    for (const char* k : {"re", "im", "frequency_hz", "damping_ratio"})
      EXPECT_TRUE(e[k].is_number()) << k;
  ASSERT_EQ(j["participation"].size(), 10u);
  EXPECT_EQ(j["participation"][0].size(), 10u);
  // The least-damped mode is the PLL's, and its dominant states are the PLL's.
  const auto& least = j["least_damped"].at(0);
  EXPECT_GT(least["im"].get<double>(), 0.0);
  EXPECT_EQ(least["dominant_states"].size(), 2u);
  EXPECT_EQ(least["mode_shape"].size(), 10u);
  // The modes in force at the point.
  EXPECT_EQ(j["operating_point"]["devices"][0]["modes"]["lvrt_active"], false);
  // The table says the same.
  const cli::CliRun t = ibrsim("smallsignal " + paper("case1"));
  ASSERT_EQ(t.code, 0) << t.err;
  EXPECT_NE(t.out.find("an equilibrium"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("zeta"), std::string::npos);
  EXPECT_NE(t.out.find("gfl.pll_integrator"), std::string::npos);
}

TEST(SmallSignalCli, NoOnFaultEquilibriumIsAResult) {
  const nlohmann::json j = smallsignal_json(paper("case1") + " --at on_fault");
  EXPECT_EQ(j["equilibrium"], false);
  EXPECT_EQ(j["operating_point"]["fault"], "f1");
  EXPECT_NE(j["equilibrium_note"].get<std::string>().find("moves"), std::string::npos)
      << j["equilibrium_note"];
  EXPECT_TRUE(j["eigenvalues"].empty());
  const nlohmann::json t = smallsignal_json(paper("case1") + " --at t=0.3");
  EXPECT_EQ(t["equilibrium"], false);
  EXPECT_EQ(t["operating_point"]["at"], "t");
  EXPECT_NE(t["equilibrium_note"].get<std::string>().find("not an equilibrium"), std::string::npos);
  EXPECT_LT(t["operating_point"]["rms_engine_check"]["max_relative_difference"].get<double>(),
            1e-3);
}

TEST(SmallSignalCli, BadInputIsExitTwoWithTheReason) {
  const std::string no_fault = cli::write_scenario("ss_no_fault.toml", R"(
[system]
s_base_mva = 100
u_base_kv = 230
f_hz = 60
[source.grid]
bus = "pcc"
u_pu = 1.0
z_pu = [0.0, 0.2]
[converter.gfl]
bus = "pcc"
s_mva = 100
i_max_pu = 1.0
i_d_ref_pu = 0.5
i_q_ref_pu = 0.0
[simulation]
t_end_s = 1.0
)")
                                   .string();
  const std::string no_device = cli::write_scenario("ss_no_device.toml", R"(
[system]
s_base_mva = 100
u_base_kv = 230
f_hz = 60
[source.grid]
bus = "a"
u_pu = 1.0
z_pu = [0.0, 0.2]
[load.l]
bus = "a"
z_pu = [1.0, 0.1]
[simulation]
t_end_s = 1.0
)")
                                    .string();
  struct Case {
    std::string args, needle;
  };
  for (const Case& c : {
           Case{paper("case1") + " --at bogus", "--at: expected pre_fault, on_fault"},
           Case{paper("case1") + " --at t=5", "outside the run"},
           Case{paper("case1") + " --at t=-0.1", "outside the run"},
           Case{paper("case1") + " --at t=abc", "expected t=SECONDS"},
           Case{paper("case1") + " --at on_fault --fault nope", "no fault \"nope\""},
           Case{paper("case1") + " --fault f1", "only with on_fault or post_fault"},
           Case{paper("case1") + " --modes -1", "--modes"},
           Case{"'" + no_fault + "' --at post_fault", "needs a fault"},
           Case{"'" + no_device + "'", "no dynamic state"},
       }) {
    const cli::CliRun r = ibrsim("smallsignal " + c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_TRUE(r.out.empty()) << c.args;
  }
}

// --sigma: the modes nearest the shift by shift-and-invert, the same as the dense solve's; the
// document says how they were found. A shift that does not read is exit 2.
TEST(SmallSignalCli, SigmaGivesTheModesNearestTheShift) {
  const nlohmann::json dense = smallsignal_json(paper("case1"));
  EXPECT_EQ(dense["method"]["eigenvalues"], "dense");
  EXPECT_EQ(dense["method"]["jacobian"], "dense");
  const nlohmann::json near = smallsignal_json(paper("case1") + " --modes 1 --sigma=-9+29j");
  EXPECT_EQ(near["method"]["eigenvalues"], "shift_invert");
  EXPECT_EQ(near["method"]["jacobian"], "sparse");
  EXPECT_EQ(near["method"]["shifts"][0]["im"], 29.0);
  ASSERT_EQ(near["eigenvalues"].size(), 2u);  // the PLL's pair
  const auto& a = dense["least_damped"][0];
  const auto& b = near["least_damped"][0];
  EXPECT_NEAR(b["re"].get<double>(), a["re"].get<double>(), 1e-8 * 30.0);
  EXPECT_NEAR(b["im"].get<double>(), a["im"].get<double>(), 1e-8 * 30.0);
  EXPECT_EQ(b["dominant_states"][0]["state"], a["dominant_states"][0]["state"]);
  for (const std::string bad : {"abc", "1+2", "1+j", "2jj", "1e999", "--1j"}) {
    const cli::CliRun r = ibrsim("smallsignal " + paper("case1") + " --sigma=" + bad);
    EXPECT_EQ(r.code, 2) << bad << "\n" << r.err;
    EXPECT_NE(r.err.find("--sigma"), std::string::npos) << bad << "\n" << r.err;
  }
  const cli::CliRun r = ibrsim("smallsignal " + paper("case1") + " --sigma=1j --modes 0");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--modes"), std::string::npos) << r.err;
}

TEST(SmallSignalCli, UnwritableOutputIsExitFour) {
  const cli::CliRun r = cli::shell(cli::binary() + " smallsignal " + paper("case1") +
                                   " --json >/dev/full 2>" + (cli::temp_dir() / "ss_err").string());
  EXPECT_EQ(r.code, 4);
}

}  // namespace
