// The ibrsim program as a user runs it: exit codes, messages, and the files it writes.
#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli/cli_run.h"

namespace {

using namespace cli;

TEST(Cli, AnalyzePrintsOneJsonObject) {
  const CliRun r = ibrsim("analyze " + paper("case1") + " --delta-deg 0 --delta-deg -30");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["fault"]["class"], "nearby");
  EXPECT_EQ(j["fault"]["delta_trend"], "decrease");
  EXPECT_EQ(j["tendency"], "high_voltage");
  EXPECT_EQ(j["equilibria"].size(), 2u);
  EXPECT_EQ(j["thevenin"]["on_fault"]["z_pu"][0], 0.1);
  EXPECT_TRUE(r.err.empty()) << r.err;
}

// A network of sources and motors alone (Case 3 without its converter): both engines run it and
// summarise the motors; the converter's metrics and waveforms are not there to report.
TEST(Cli, AScenarioWithoutAConverterSimulates) {
  std::string text = slurp(std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/case3.toml");
  const auto from = text.find("[converter.gfl]"), to = text.find("[fault.f1]");
  ASSERT_NE(from, std::string::npos);
  text.erase(from, to - from);
  const fs::path file = temp_dir() / "motor_only.toml";
  std::ofstream(file) << text;
  for (const char* engine : {"rms", "emt"}) {
    const fs::path out = temp_dir() / (std::string("motor_only_") + engine);
    const CliRun r = ibrsim("simulate '" + file.string() + "' --engine " + engine + " --out '" +
                            out.string() + "'");
    ASSERT_EQ(r.code, 0) << engine << ": " << r.err;
    EXPECT_NE(r.out.find("motor im"), std::string::npos) << r.out;
    const auto j = nlohmann::json::parse(slurp(out / "summary.json"));
    EXPECT_EQ(j["converter"], "");
    EXPECT_TRUE(j["converters"].empty());
    EXPECT_FALSE(j.contains("strategy"));
    EXPECT_FALSE(j["motors"]["im"]["stalled"].get<bool>()) << engine;
    EXPECT_GT(j["motors"]["im"]["max_slip"].get<double>(), 0.03) << engine;  // the fault slowed it
    EXPECT_EQ(slurp(out / "timeseries.csv").rfind("t_s,im.slip,", 0), 0u);
  }
  const CliRun w = ibrsim("simulate '" + file.string() + "' --engine emt --waveforms --out '" +
                          (temp_dir() / "motor_only_w").string() + "'");
  EXPECT_EQ(w.code, 2);
  EXPECT_NE(w.err.find("the scenario has no converter"), std::string::npos) << w.err;
  // The studies judged at a converter still need one.
  EXPECT_EQ(ibrsim("cct '" + file.string() + "'").code, 2);
}

TEST(Cli, SetOverridesTheStrategy) {
  const CliRun r =
      ibrsim("analyze " + paper("case1") + " --set converter.gfl.lvrt.strategy=decoupled");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["strategy"], "decoupled");
}

TEST(Cli, WritesTheSurfaceAndThePhaseDiagram) {
  const fs::path csv = temp_dir() / "sub" / "fig3.csv", pd = temp_dir() / "fig6.json";
  CliRun r = ibrsim("analyze " + paper("fig3") + " --surface '" + csv.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string text = slurp(csv);
  EXPECT_EQ(text.substr(0, text.find('\n')),
            "u_pu,theta_v_deg,p_actual_pu,q_actual_pu,p_ideal_pu,q_ideal_pu");
  r = ibrsim("analyze " + paper("fig6") + " --phase-diagram '" + pd.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(slurp(pd));
  EXPECT_TRUE(j.contains("reference_circle"));
  EXPECT_TRUE(j.contains("higher_voltage_directions_deg"));
}

TEST(Cli, HelpAndVersionExitZero) {
  EXPECT_EQ(ibrsim("--help").code, 0);
  EXPECT_EQ(ibrsim("analyze --help").code, 0);
  EXPECT_EQ(ibrsim("--version").code, 0);
}

// Each class of bad input: exit code 2 and a message with the file, line and key.
struct BadInput {
  const char* name;
  std::string args;
  std::string expected;
};

class CliBadInput : public ::testing::TestWithParam<BadInput> {};

// What gtest prints for a parameter (in --gtest_list_tests and in failures): the case's name.
// Without it gtest dumps the struct's bytes (heap pointers), and gtest_discover_tests copies that
// "# GetParam() = 72-byte object <...>" into the ctest names, which then change with every build.
void PrintTo(const BadInput& b, std::ostream* os) {
  *os << b.name;
}

// The test names: each case's `name`, anything but a letter or a digit as '_' (gtest refuses
// duplicates within an instantiation).
std::string BadInputName(const ::testing::TestParamInfo<BadInput>& info) {
  std::string name = info.param.name;
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name.empty() ? "case" + std::to_string(info.index) : name;
}

TEST_P(CliBadInput, IsRefusedWithExitCode2AndAClearMessage) {
  const CliRun r = ibrsim(GetParam().args);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find(GetParam().expected), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

std::string case1_with(const std::string& from, const std::string& to) {
  std::string text = slurp(std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/case1.toml");
  const auto pos = text.find(from);
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  static int n = 0;
  return "'" + write_scenario("bad" + std::to_string(n++) + ".toml", text).string() + "'";
}

INSTANTIATE_TEST_SUITE_P(
    Classes, CliBadInput,
    ::testing::Values(
        BadInput{"unknown_key", "analyze " + case1_with("s_mva = 120", "s_mvaa = 120"),
                 "converter.gfl.s_mvaa: unknown key (did you mean 's_mva'?)"},
        BadInput{"wrong_type", "analyze " + case1_with("u_pu = 1.03", "u_pu = \"high\""),
                 ":12: source.grid.u_pu: expected a number, got the string \"high\""},
        BadInput{
            "unknown_bus", "analyze " + paper("case1") + " --set converter.gfl.bus=pcd",
            "--set converter.gfl.bus=pcd: converter.gfl.bus: unknown bus \"pcd\" (did you mean "
            "\"pcc\"?)"},
        BadInput{"missing_bus",
                 "analyze " + case1_with("[converter.gfl]\nbus = \"pcc\"", "[converter.gfl]"),
                 "converter.gfl.bus: missing required key"},
        BadInput{"disconnected",
                 "analyze " + case1_with("[simulation]",
                                         "[branch.x]\nfrom = \"a\"\nto = \"b\"\n"
                                         "z_pu = [0, 0.1]\n[simulation]"),
                 "the network is disconnected"},
        BadInput{"negative_base", "analyze " + paper("case1") + " --set system.s_base_mva=-100",
                 "system.s_base_mva: expected a positive number, got -100"},
        BadInput{"id_above_imax",
                 "analyze " + paper("case1") + " --set converter.gfl.i_d_ref_pu=1.5",
                 "converter.gfl.i_d_ref_pu: expected at most i_max_pu = 1 (got 1.5)"},
        BadInput{"non_finite", "analyze " + case1_with("u_pu = 1.03", "u_pu = nan"),
                 "source.grid.u_pu: expected a finite number"},
        BadInput{"malformed_set", "analyze " + paper("case1") + " --set converter.gfl.pll.ki",
                 "malformed --set: expected KEY=VALUE"},
        BadInput{"unreadable_file", "analyze /nonexistent/case.toml",
                 "/nonexistent/case.toml: cannot open the scenario file for reading"},
        BadInput{"unknown_strategy",
                 "analyze " + paper("case1") + " --set converter.gfl.lvrt.strategy=fast",
                 "unknown value \"fast\""},
        BadInput{"fault_after_end", "analyze " + paper("case1") + " --set fault.f1.start_s=5",
                 "fault.f1.start_s: expected a fault start before simulation.t_end_s"},
        BadInput{"unknown_converter", "analyze " + paper("case1") + " --converter nope",
                 "no converter named \"nope\""},
        BadInput{"unknown_option", "analyze " + paper("case1") + " --frobnicate", "frobnicate"},
        BadInput{"missing_argument", "analyze", "scenario"}),
    BadInputName);

TEST(Cli, SimulateWritesTheSeriesAndTheSummary) {
  const fs::path out = temp_dir() / "sim_case1";
  const CliRun r = ibrsim("simulate " + paper("case1") + " --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("synchronism"), std::string::npos) << r.out;
  const std::string csv = slurp(out / "timeseries.csv");
  // One converter: its unprefixed columns first, then every device's channels.
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "t_s,delta_deg,omega_rad_s,theta_v_deg,u_pu,p_mw,q_mvar,i_d_pu,i_q_pu,lvrt_active,"
            "decoupled_active,gfl.delta_deg,gfl.omega_rad_s,gfl.theta_v_deg,gfl.u_pu,gfl.p_mw,"
            "gfl.q_mvar,gfl.i_d_pu,gfl.i_q_pu,gfl.lvrt_active,gfl.decoupled_active,gfl.i_pu");
  const auto j = nlohmann::json::parse(slurp(out / "summary.json"));
  for (const char* k :
       {"max_voltage_pu_post", "min_voltage_pu_post", "max_q_mvar_post", "min_q_mvar_post",
        "min_p_mw_post", "q_zero_time_s", "delta_change_on_fault_deg", "recovery_time_s",
        "synchronism", "max_udc_pu", "engine", "steps"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["engine"], "rms");
  // 1 s at 1 ms: 1001 rows plus the header.
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1002);
}

TEST(Cli, SimulateWithMotorAndDcLinkAddsColumns) {
  const fs::path out = temp_dir() / "sim_case3";
  const CliRun r = ibrsim("simulate " + paper("case3") + " --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string csv = slurp(out / "timeseries.csv");
  EXPECT_NE(csv.substr(0, csv.find('\n')).find(",u_dc_pu,motor_im_slip,motor_im_speed_pu"),
            std::string::npos);
}

TEST(Cli, LossOfSynchronismIsAResultNotAnError) {
  // Case 2 with Table II's K_p = 200: the PLL slips poles during the fault.
  const fs::path out = temp_dir() / "sim_los";
  const CliRun r = ibrsim("simulate " + paper("case2") + " --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(slurp(out / "summary.json"))["synchronism"], "lost");
}

TEST(Cli, SolverFailureIsExitCode3WithTheTimeAndState) {
  // The ideal decoupled law activates 0.1 s into Case 1's 0.15 s bolted fault: eq. (11) has no
  // solution.
  const CliRun r =
      ibrsim("simulate " + paper("case1") + " --out '" + (temp_dir() / "fail").string() +
             "' --set converter.gfl.lvrt.strategy=decoupled"
             " --set converter.gfl.dynamics.measurement_tau_s=0"
             " --set converter.gfl.dynamics.current_tau_s=0"
             " --set converter.gfl.dynamics.delay_s=0");
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("at t = 0.200000 s"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("U_c = "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("eq. 11"), std::string::npos) << r.err;
}

// The issue's reproducers (#10): each ends in a correct result or a clear refusal.
struct Refusal {
  std::string name, args;
  int code;
  std::string message;
};
std::string RefusalName(const testing::TestParamInfo<Refusal>& info) {
  return info.param.name;
}
void PrintTo(const Refusal& r, std::ostream* os) {
  *os << r.name;
}
class CliRefusal : public testing::TestWithParam<Refusal> {};

TEST_P(CliRefusal, EndsInAClearRefusalNotAWrongAnswer) {
  const Refusal& c = GetParam();
  const CliRun r =
      ibrsim(c.args + " --out '" + (temp_dir() / ("refusal_" + c.name)).string() + "'");
  EXPECT_EQ(r.code, c.code) << r.err;
  EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
}

const std::string kZeroDynamics =
    " --set converter.gfl.dynamics.measurement_tau_s=0 --set converter.gfl.dynamics.current_tau_s=0"
    " --set converter.gfl.dynamics.delay_s=0";

INSTANTIATE_TEST_SUITE_P(
    Issue10, CliRefusal,
    testing::Values(
        // The ideal converter in EMT: the loop through the network inductance is unstable.
        Refusal{"emt_ideal_source_without_lags",
                "simulate " + paper("case1") +
                    " --engine emt --set converter.gfl.emt_model=ideal_current_source" +
                    kZeroDynamics,
                2, "of at least 0.597 ms"},
        Refusal{"emt_averaged_without_lags_remote_fault",
                "simulate " + paper("case2") + " --engine emt --set converter.gfl.pll.kp=20" +
                    kZeroDynamics,
                2, "converter.gfl.dynamics: the EMT averaged converter"},
        Refusal{"emt_pll_gain_unstable_through_the_network",
                "simulate " + paper("case1") + " --engine emt --set converter.gfl.pll.kp=3e4", 2,
                "converter.gfl.pll.kp: K_p = 3e+04"},
        Refusal{"emt_step_too_coarse",
                "simulate " + paper("case1") + " --engine emt --set simulation.step_s=1e-3", 2,
                "simulation.step_s: the EMT step 0.001 s is too coarse"},
        Refusal{"emt_step_too_coarse_for_the_current_loop",
                "simulate " + paper("case1") + " --engine emt --set simulation.step_s=1e-4", 2,
                "the current loop's feed-forward"},
        Refusal{
            "dc_link_without_phase_margin",
            "simulate " + paper("case3") + " --engine emt --set converter.gfl.dc_link.u_dc_kv=1e-9",
            2, "has no phase margin"},
        // Without a transport delay the continuous DC loop always has a phase margin; the EMT
        // engine's one-step sampling delay does not leave it one.
        Refusal{"emt_step_beyond_the_dc_loop_delay_margin",
                "simulate " + paper("case3") +
                    " --engine emt --set converter.gfl.dynamics.delay_s=0 --set "
                    "converter.gfl.dc_link.u_dc_kv=1",
                2, "the DC-voltage loop, whose phase margin a delay of"},
        Refusal{"motor_inertia_absurd",
                "simulate " + paper("case3") + " --engine emt --set motor.im.h_s=1e-9", 2,
                "motor.im.h_s: expected an inertia constant between 0.01 and 100 s"},
        // A PLL far faster than anything else: bounded work, then a numerical failure. (At
        // the default rtol of 1e-6 IDA gets through K_p = 1e7 in 15 000 steps, a PLL spinning
        // at the same rate as at rtol 1e-8; rtol 1e-4 needs more steps than the budget.)
        Refusal{"rms_pll_gain_beyond_the_step_budget",
                "simulate " + paper("case1") +
                    " --set converter.gfl.pll.kp=1e7 --set simulation.rtol=1e-4",
                3, "steps for"},
        Refusal{"rms_pll_gain_far_beyond_the_step_budget",
                "simulate " + paper("case1") + " --set converter.gfl.pll.kp=1e8", 3, "steps for"}),
    RefusalName);

TEST(Cli, AFaultAtTimeZeroRunsInBothEngines) {
  for (const char* engine : {"rms", "emt"}) {
    const fs::path out = temp_dir() / (std::string("t0_") + engine);
    const CliRun r = ibrsim("simulate " + paper("case1") + " --engine " + engine +
                            " --set fault.f1.start_s=0 --out '" + out.string() + "'");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto j = nlohmann::json::parse(slurp(out / "summary.json"));
    EXPECT_EQ(j["synchronism"], "kept") << engine;
    EXPECT_LT(j["delta_change_on_fault_deg"].get<double>(), -10.0) << engine;
  }
}

TEST(Cli, AFaultStillAppliedAtTheEndLeavesSynchronismUndetermined) {
  for (const char* engine : {"rms", "emt"}) {
    const fs::path out = temp_dir() / (std::string("unclr_") + engine);
    const CliRun r = ibrsim("simulate " + paper("case1") + " --engine " + engine +
                            " --set fault.f1.duration_s=5 --set simulation.t_end_s=0.3 --out '" +
                            out.string() + "'");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto j = nlohmann::json::parse(slurp(out / "summary.json"));
    EXPECT_EQ(j["synchronism"], "undetermined") << engine;
    EXPECT_TRUE(j["delta_change_on_fault_deg"].is_null()) << engine;
    EXPECT_FALSE(j["faults"]["f1"]["cleared"].get<bool>()) << engine;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Simulate, CliBadInput,
    ::testing::Values(
        BadInput{"unknown_strategy",
                 "simulate " + paper("case1") + " --set converter.gfl.lvrt.strategy=smart",
                 "converter.gfl.lvrt.strategy: unknown value \"smart\""},
        BadInput{"motor_on_missing_bus",
                 "simulate " + paper("case3") + " --set motor.im.bus=nowhere",
                 "motor.im.bus: unknown bus \"nowhere\""},
        BadInput{"t_end_not_positive", "simulate " + paper("case1") + " --set simulation.t_end_s=0",
                 "simulation.t_end_s: expected a positive number"},
        BadInput{"fault_after_end", "simulate " + paper("case1") + " --set fault.f1.start_s=1.5",
                 "fault.f1.start_s: expected a fault start before simulation.t_end_s = 1 s"},
        BadInput{"unknown_engine", "simulate " + paper("case1") + " --engine pscad",
                 "engine \"pscad\" is not available"},
        BadInput{"comtrade_needs_emt", "simulate " + paper("case1") + " --comtrade",
                 "--comtrade: instantaneous waveforms need --engine emt"},
        BadInput{"motor_unknown_model",
                 "simulate " + paper("case3") + " --set motor.im.model=fifth_order",
                 "motor.im.model: unknown value \"fifth_order\" (did you mean \"first_order\"?); "
                 "expected one of: first_order, third_order"},
        BadInput{"trip_unknown_branch",
                 "simulate " + paper("case1") + " --set 'fault.f1.trip_branches=[\"zd\"]'",
                 "fault.f1.trip_branches: unknown branch \"zd\" (did you mean \"zc\"?); known "
                 "branches: zc"},
        BadInput{"trip_islands",
                 "simulate " + paper("case1") + " --set 'fault.f1.trip_branches=[\"zc\"]'",
                 "opening these branches disconnects bus(es) pcc from source 'grid'"},
        BadInput{"trip_not_strings",
                 "simulate " + paper("case1") + " --set fault.f1.trip_branches=[1]",
                 "fault.f1.trip_branches: expected an array of strings, found an integer in it"},
        BadInput{"emt_step_too_small",
                 "simulate " + paper("case1") + " --set simulation.step_s=1e-12",
                 "simulation.step_s: expected an EMT step between 0.1 µs and 1 ms"},
        BadInput{"base_voltage_absurd",
                 "simulate " + paper("case1") + " --set system.u_base_kv=1e-300",
                 "system.u_base_kv: expected between 0.001 and 10000"},
        BadInput{"capacitive_fault", "simulate " + paper("case1") + " --set fault.f1.z_ohm=[0,-1]",
                 "fault.f1.z_ohm: expected a non-negative reactance"},
        BadInput{"motor_missing_rating",
                 "simulate " +
                     case1_with("[fault.f1]", "[motor.m]\nbus = \"load\"\np_mw = 50\n[fault.f1]"),
                 "motor.m.s_mva: missing required key"}),
    BadInputName);

TEST(Cli, DomainWritesTheBoundaryAndTheGrid) {
  const fs::path out = temp_dir() / "domain";
  const CliRun r = ibrsim("domain " + paper("fig12") + " --method both --grid-points 41 --out '" +
                          out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* k :
       {"strategy", "method", "window", "equilibria", "area_fraction", "boundary_points"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["equilibria"]["stable"].size(), 1u);
  EXPECT_GT(j["boundary_points"].get<long>(), 100);
  const std::string b = slurp(out / "boundary.csv"), g = slurp(out / "grid.csv");
  EXPECT_EQ(b.substr(0, b.find('\n')), "delta_deg,omega_rad_s,branch");
  EXPECT_EQ(g.substr(0, g.find('\n')), "delta_deg,omega_rad_s,stable");
  EXPECT_EQ(std::count(g.begin(), g.end(), '\n'), 41 * 41 + 1);
  EXPECT_TRUE(r.err.empty()) << "no progress output when stderr is not a terminal: " << r.err;
}

TEST(Cli, CctPrintsTheBracket) {
  const CliRun r = ibrsim("cct " + paper("fig12") + " --tol-s 1e-3");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["criterion"], "synchronism");
  EXPECT_EQ(j["engine"], "rms");
  EXPECT_EQ(j["strategy"], "traditional");
  const double lo = j["bracket_s"][0], hi = j["bracket_s"][1];
  EXPECT_LE(hi - lo, 1e-3);
  EXPECT_DOUBLE_EQ(j["cct_s"].get<double>(), lo);
  EXPECT_GT(j["simulations"].get<int>(), 4);
  EXPECT_TRUE(r.err.empty()) << r.err;
}

TEST(Cli, CctSaysWhenNothingIsUnstable) {
  const CliRun r = ibrsim("cct " + paper("fig12") + " --max-s 0.05");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["cct_s"].is_null());
  EXPECT_NE(j["message"].get<std::string>().find("no unstable duration"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(
    DomainCct, CliBadInput,
    ::testing::Values(
        BadInput{"unknown_curve", "cct " + paper("case3") + " --criterion lvrt-curve:gbt1996",
                 "unknown LVRT curve \"gbt1996\" (did you mean \"gbt19963\"?)"},
        BadInput{"unknown_criterion", "cct " + paper("case3") + " --criterion fast",
                 "unknown criterion \"fast\""},
        BadInput{"domain_with_motor", "domain " + paper("case3"),
                 "the stability domain is computed for impedance loads only"},
        BadInput{"domain_bad_method", "domain " + paper("fig12") + " --method fast", "method"},
        BadInput{"cct_no_fault", "cct " + paper("fig12") + " --fault f9", "no fault named \"f9\""},
        BadInput{"cct_bad_engine", "cct " + paper("fig12") + " --engine phasor",
                 "engine \"phasor\" is not available; available: rms, emt"}),
    BadInputName);

TEST(Cli, SimulateEmtWritesTheSameColumnsAndTheWaveforms) {
  const fs::path out = temp_dir() / "sim_emt";
  const CliRun r = ibrsim("simulate " + paper("case1") + " --engine emt --waveforms --out '" +
                          out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string csv = slurp(out / "timeseries.csv"), w = slurp(out / "waveforms.csv");
  // One converter: its unprefixed columns first, then every device's channels.
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "t_s,delta_deg,omega_rad_s,theta_v_deg,u_pu,p_mw,q_mvar,i_d_pu,i_q_pu,lvrt_active,"
            "decoupled_active,gfl.delta_deg,gfl.omega_rad_s,gfl.theta_v_deg,gfl.u_pu,gfl.p_mw,"
            "gfl.q_mvar,gfl.i_d_pu,gfl.i_q_pu,gfl.lvrt_active,gfl.decoupled_active,gfl.i_pu");
  EXPECT_EQ(w.substr(0, w.find('\n')), "t_s,v_a_pu,v_b_pu,v_c_pu,i_a_pu,i_b_pu,i_c_pu");
  EXPECT_EQ(nlohmann::json::parse(slurp(out / "summary.json"))["engine"], "emt");
  // --waveforms needs the EMT engine.
  EXPECT_EQ(ibrsim("simulate " + paper("case1") + " --waveforms --out '" + out.string() + "'").code,
            2);
}

TEST(Cli, NoOperatingPointIsANumericalFailureWithExitCode3) {
  // A weak grid that cannot take the reference current: |U − Z·k·I| = |U'_g| has no root.
  const CliRun r = ibrsim("analyze " + paper("case1") +
                          " --set branch.zc.z_pu=[0.0,3.0] --set converter.gfl.lvrt.strategy=none");
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("no pre-fault operating point"), std::string::npos) << r.err;
}

}  // namespace
