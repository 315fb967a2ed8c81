// Hostile input and hostile surroundings (issue #15): every hole found by trying the program as
// a new user would, each refused with where and why or computed correctly; output that is
// written whole or not at all, also with several runs into one folder and a full disk.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli/cli_run.h"

namespace {

using namespace cli;

std::string q(const fs::path& p) {
  return "'" + p.string() + "'";
}

// The case file's text with `from` replaced by `to` (which must occur).
std::string edited(const std::string& name, const std::string& from, const std::string& to) {
  std::string text = slurp(fs::path(IBRSIM_SOURCE_DIR) / "cases/paper" / (name + ".toml"));
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

std::map<std::string, std::string> files_in(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) out[e.path().filename().string()] = slurp(e.path());
  return out;
}

// ---- --set -------------------------------------------------------------------------------------

TEST(HostileInput, LineBreakInASetValueIsRefusedNotHalfApplied) {
  const CliRun r = ibrsim("analyze " + paper("case1") +
                          " --set \"$(printf 'system.f_hz=60\\nconverter.gfl.pll.kp=1e5')\"");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--set system.f_hz=60\\x0aconverter.gfl.pll.kp=1e5"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("line break"), std::string::npos) << r.err;
  // One line per error, whatever the input held.
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(HostileInput, ASetValueIsOneTomlValue) {
  const CliRun r = ibrsim("analyze " + paper("case1") + " --set 'system.f_hz=60 x = 1'");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--set system.f_hz=60 x = 1"), std::string::npos) << r.err;
}

TEST(HostileInput, TheDocumentedSecondFaultExampleWorks) {
  // docs/CLI.md: `--set fault.f2.bus=pcc` adds a second (bolted) fault, its other keys default.
  const CliRun r = ibrsim("simulate " + paper("case1") + " --set fault.f2.bus=pcc --out " +
                          q(temp_dir() / "f2"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(slurp(temp_dir() / "f2" / "summary.json"));
  EXPECT_EQ(j["faults"]["f2"]["bus"], "pcc");
  // A mistake in a table only --set created is blamed on that --set, not on the file.
  const CliRun bad = ibrsim("analyze " + paper("case1") + " --set fault.f2.bux=pcc");
  EXPECT_EQ(bad.code, 2);
  EXPECT_EQ(bad.err.rfind("ibrsim: error: --set fault.f2.bux=pcc: ", 0), 0u) << bad.err;
}

// ---- names and sizes ---------------------------------------------------------------------------

TEST(HostileInput, ANewlineInAFileNameKeepsTheComtradeHeaderOneLine) {
  const fs::path file = write_scenario(
      "two\nlines.toml", slurp(fs::path(IBRSIM_SOURCE_DIR) / "cases/paper/case1.toml"));
  const fs::path out = temp_dir() / "comtrade_nl";
  const CliRun r = ibrsim("simulate " + q(file) +
                          " --engine emt --comtrade --set simulation.t_end_s=0.06 "
                          "--set fault.f1.start_s=0.05 --out " +
                          q(out));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string cfg = slurp(out / "two_lines.cfg");
  EXPECT_EQ(cfg.substr(0, cfg.find("\r\n")), "two_lines,ibrsim gfl,1999");
}

TEST(HostileInput, ControlCharactersInATableNameAreRefused) {
  const fs::path file =
      write_scenario("ctl.toml", edited("case1", "[converter.gfl]", "[converter.\"g\\nfl\"]"));
  const CliRun r = ibrsim("analyze " + q(file));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("ctl.toml:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("letters, digits"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(HostileInput, AnEndlessInputIsRefusedAtSixteenMebibytes) {
  const CliRun r = ibrsim("analyze /dev/zero");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("/dev/zero: the scenario file is larger than 16 MiB"), std::string::npos)
      << r.err;
}

TEST(HostileInput, PllAndLvrtTablesAreOptional) {
  std::string text = edited("case1", "pll = { kp = 20.0, ki = 1000.0 }", "");
  const auto at = text.find("lvrt = {");
  ASSERT_NE(at, std::string::npos);
  text.erase(at, text.find('\n', at) - at);
  const CliRun r = ibrsim("analyze " + q(write_scenario("defaults.toml", text)));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["strategy"], "traditional");
}

TEST(HostileInput, ConflictingIdealSourcesAreRefusedWithTheirLine) {
  const CliRun r = ibrsim("analyze " + paper("case1") +
                          " --set 'source.grid.z_pu=[0,0]' --set source.g2.bus=load "
                          "--set source.g2.u_pu=1.1 --set 'source.g2.z_pu=[0,0]'");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_TRUE(std::regex_search(r.err, std::regex("case1\\.toml:[0-9]+: source\\.grid\\.u_pu: .*"
                                                  "ideal source 'g2'")))
      << r.err;
  // A bolted fault on an ideal source: infinite current, refused where the fault is.
  const CliRun f = ibrsim("analyze " + paper("case1") +
                          " --set 'source.grid.z_pu=[0,0]' --set 'fault.f1.z_ohm=[0,0]'");
  EXPECT_EQ(f.code, 2) << f.err;
  EXPECT_NE(f.err.find("--set fault.f1.z_ohm=[0,0]: fault.f1.z_ohm: a bolted fault"),
            std::string::npos)
      << f.err;
}

// ---- motors ------------------------------------------------------------------------------------

TEST(HostileInput, NegativeStatorReactanceIsRefused) {
  const CliRun r = ibrsim("simulate " + paper("case3") + " --set 'motor.im.z_s_pu=[0, -0.3]'");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("motor.im.z_s_pu: expected a non-negative stator leakage reactance"),
            std::string::npos)
      << r.err;
}

TEST(HostileInput, AnUnloadedMotorIsRefusedNotAFailedSteadyState) {
  const CliRun r = ibrsim("simulate " + paper("case3") + " --set motor.im.p_mw=1e-9");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--set motor.im.p_mw=1e-9: motor.im.p_mw: expected at least"),
            std::string::npos)
      << r.err;
  // The smallest accepted load has a steady state and runs in both engines.
  const std::string small = " --set motor.im.p_mw=4e-4 --set simulation.t_end_s=0.3 --out " +
                            q(temp_dir() / "small_motor");
  for (const char* engine : {"rms", "emt"}) {
    const CliRun ok = ibrsim("simulate " + paper("case3") + small + " --engine " + engine);
    EXPECT_EQ(ok.code, 0) << engine << ": " << ok.err;
  }
}

// ---- one operating-point check
// -------------------------------------------------------------------

TEST(HostileInput, AnalyzeAndSimulateRefuseTheSameAntiAlignedOperatingPoint) {
  // 300 pu of line charging: the only steady state has the PLL opposite the voltage.
  const std::string set = " --set branch.zc.b_pu=300";
  const CliRun a = ibrsim("analyze " + paper("case1") + set);
  EXPECT_EQ(a.code, 3) << a.err;
  EXPECT_NE(a.err.find("no pre-fault operating point"), std::string::npos) << a.err;
  for (const char* engine : {"rms", "emt"}) {
    const CliRun s = ibrsim("simulate " + paper("case1") + set + " --engine " + engine + " --out " +
                            q(temp_dir() / "anti"));
    EXPECT_EQ(s.code, 3) << engine << ": " << s.err;
    EXPECT_NE(s.err.find("no pre-fault operating point"), std::string::npos) << s.err;
  }
}

// ---- limits of one engine ----------------------------------------------------------------------

TEST(HostileInput, TheEmtStepLimitIsTheEmtEnginesAlone) {
  // 2000 s at a 0.1 µs EMT step: 2e10 EMT steps; the RMS engine does not take them.
  const std::string set =
      " --set simulation.t_end_s=2000 --set simulation.output_step_s=1 --set simulation.step_s=1e-7"
      " --set fault.f1.start_s=1000 --set fault.f1.duration_s=0.1";
  const CliRun rms =
      ibrsim("simulate " + paper("case1") + set + " --out " + q(temp_dir() / "long_rms"));
  EXPECT_EQ(rms.code, 0) << rms.err;
  const CliRun emt = ibrsim("simulate " + paper("case1") + set + " --engine emt --out " +
                            q(temp_dir() / "long_emt"));
  EXPECT_EQ(emt.code, 2) << emt.err;
  EXPECT_NE(emt.err.find("--set simulation.t_end_s=2000: simulation.t_end_s: 2e+10 EMT steps"),
            std::string::npos)
      << emt.err;
  const CliRun cct = ibrsim("cct " + paper("case1") + set + " --engine emt");
  EXPECT_EQ(cct.code, 2) << cct.err;
}

// ---- study options -----------------------------------------------------------------------------

TEST(HostileInput, NonFiniteStudyOptionsAreRefused) {
  for (const std::string& opt :
       {std::string("--delta-half-width-deg nan"), std::string("--omega-max nan"),
        std::string("--omega-max -1"), std::string("--grid-points 0")}) {
    const CliRun r =
        ibrsim("domain " + paper("fig12") + " " + opt + " --out " + q(temp_dir() / "dom_bad"));
    EXPECT_EQ(r.code, 2) << opt << ": " << r.err;
    EXPECT_NE(r.err.find(opt.substr(0, opt.find(' ')) + ":"), std::string::npos) << r.err;
  }
  const CliRun a = ibrsim("analyze " + paper("case1") + " --delta-deg nan");
  EXPECT_EQ(a.code, 2) << a.err;
  EXPECT_NE(a.err.find("--delta-deg: expected a PLL angle"), std::string::npos) << a.err;
  const CliRun c = ibrsim("cct " + paper("case1") + " --tol-s nan");
  EXPECT_EQ(c.code, 2) << c.err;
}

TEST(HostileInput, TheDomainOfAFirstOrderPllIsRefusedWithTheReason) {
  const CliRun r = ibrsim("domain " + paper("fig12") +
                          " --set converter.gfl.pll.ki=0 --method both "
                          "--out " +
                          q(temp_dir() / "dom_ki0"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--set converter.gfl.pll.ki=0: converter.gfl.pll.ki: "), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("first order"), std::string::npos) << r.err;
}

TEST(HostileInput, APllTooFastForTheStepBudgetIsRefused) {
  const CliRun r = ibrsim("domain " + paper("fig12") + " --set converter.gfl.pll.kp=1e7 --out " +
                          q(temp_dir() / "dom_kp"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("converter.gfl.pll.kp: kp = 10000000"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("budget"), std::string::npos) << r.err;
}

TEST(HostileInput, AFastPllGetsAStepShortEnoughAndBothMethodsAgree) {
  // K_p = 2000 (100 times the paper's): the default 1 ms RK4 step would be unstable.
  const CliRun r = ibrsim("domain " + paper("fig12") +
                          " --set converter.gfl.pll.kp=2000 --method both --grid-points 41 --out " +
                          q(temp_dir() / "dom_fast"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_LT(j["step_s"].get<double>(), 1e-3);
  const double rev = j["area_fraction"]["reverse"], grid = j["area_fraction"]["grid"];
  EXPECT_NEAR(rev, grid, 0.05) << j.dump();
  EXPECT_TRUE(j["notes"].empty()) << j.dump();
}

// ---- output ------------------------------------------------------------------------------------

TEST(HostileOutput, AFullStdoutIsAnErrorNotASilentSuccess) {
  for (const std::string& cmd :
       {"analyze " + paper("case1"), "cct " + paper("case1"), std::string("--help")}) {
    const CliRun r = shell(binary() + " " + cmd + " >/dev/full");
    EXPECT_EQ(r.code, 4) << cmd << ": " << r.err;
    EXPECT_NE(r.err.find("ibrsim: output error: standard output: writing failed"),
              std::string::npos)
        << r.err;
  }
  // A device as the output file is written in place (and fails), never replaced.
  const CliRun s = ibrsim("analyze " + paper("fig3") + " --surface /dev/full");
  EXPECT_EQ(s.code, 4) << s.err;
  EXPECT_NE(s.err.find("/dev/full: writing failed: No space left on device"), std::string::npos)
      << s.err;
  EXPECT_FALSE(fs::is_regular_file("/dev/full"));
}

TEST(HostileOutput, AFullDiskLeavesNoSummaryAndNoPartialFile) {
  const fs::path out = temp_dir() / "full_disk";
  // ulimit -f: at most 64 blocks per file; the time series (about 300 kB) does not fit. With
  // SIGXFSZ ignored, the write fails with EFBIG as on a full disk.
  const CliRun r = shell("ulimit -f 64; trap '' XFSZ; " + binary() + " simulate " + paper("case1") +
                         " --out " + q(out));
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_NE(r.err.find(out.string() + "/timeseries.csv: writing failed: File too large"),
            std::string::npos)
      << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;  // nothing reported as written
  for (const auto& e : fs::directory_iterator(out))
    EXPECT_EQ(e.path().filename().string().rfind(".ibrsim.", 0), 0u) << e.path();
}

TEST(HostileOutput, AnOutputFolderThatIsAFileIsAnOutputError) {
  const fs::path file = write_scenario("not_a_folder", "x");
  const CliRun r = ibrsim("simulate " + paper("case1") + " --out " + q(file));
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_NE(r.err.find("exists and is not a folder"), std::string::npos) << r.err;
}

TEST(HostileOutput, ConcurrentRunsIntoOneFolderLeaveOneRunsCompleteSet) {
  const fs::path out = temp_dir() / "concurrent";
  // Six runs that differ in length (so every file tells which run wrote it), one with the EMT
  // waveforms, all started together, five times (without the lock about one round in four mixes).
  for (int round = 0; round < 5; ++round) {
    std::string script;
    for (int i = 0; i < 6; ++i) {
      const double t_end = 0.4 + 0.1 * i;
      script += binary() + " simulate " + paper("case1") +
                " --set simulation.t_end_s=" + std::to_string(t_end) + " --out " + q(out) +
                (i == 5 ? " --engine emt --waveforms" : "") + " >/dev/null 2>&1 || echo fail & ";
    }
    const CliRun r = shell(script + "wait");
    ASSERT_EQ(r.out, "") << "a run failed in round " << round;
    const auto files = files_in(out);
    const auto summary = nlohmann::json::parse(files.at("summary.json"));
    const double t_end = summary["t_end_s"];
    // The time series is the same run's: its last row is at that run's t_end_s.
    const std::string& ts = files.at("timeseries.csv");
    const auto last = ts.rfind('\n', ts.size() - 2);
    EXPECT_NEAR(std::stod(ts.substr(last + 1)), t_end, 1e-9) << "round " << round;
    // Waveforms only beside the EMT run's summary; nothing else, no temporary files.
    EXPECT_EQ(files.count("waveforms.csv"), summary["engine"] == "emt" ? 1u : 0u);
    for (const auto& [name, text] : files)
      EXPECT_TRUE(name == "summary.json" || name == "timeseries.csv" || name == "waveforms.csv" ||
                  name.rfind(".ibrsim.", 0) == 0)
          << name;
  }
}

TEST(HostileOutput, TheSameInputGivesByteIdenticalFiles) {
  const std::string args = " --engine emt --comtrade --waveforms --set simulation.t_end_s=0.3";
  const fs::path a = temp_dir() / "same_a", b = temp_dir() / "same_b";
  ASSERT_EQ(ibrsim("simulate " + paper("case1") + args + " --out " + q(a)).code, 0);
  ASSERT_EQ(ibrsim("simulate " + paper("case1") + args + " --out " + q(b)).code, 0);
  const auto fa = files_in(a), fb = files_in(b);
  ASSERT_EQ(fa.size(), fb.size());
  for (const auto& [name, text] : fa) {
    if (name == ".ibrsim.lock") continue;
    EXPECT_TRUE(fb.count(name) && fb.at(name) == text) << name;
  }
  for (const char* cmd : {"analyze", "domain"}) {
    const std::string base =
        std::string(cmd) + " " + paper(cmd == std::string("analyze") ? "case1" : "fig12");
    const CliRun x = ibrsim(base + (cmd == std::string("domain") ? " --out " + q(a / "d") : ""));
    const CliRun y = ibrsim(base + (cmd == std::string("domain") ? " --out " + q(a / "d") : ""));
    ASSERT_EQ(x.code, 0) << x.err;
    EXPECT_EQ(x.out, y.out) << cmd;
  }
}

}  // namespace
