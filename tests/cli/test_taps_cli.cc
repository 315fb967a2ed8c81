// Off-nominal taps and phase shifters from the command line: the reader's refusals (with the
// file, the line and the key) and the ngspice exporter's, exit 2; both engines run them.
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "cli/cli_run.h"

namespace {

using namespace cli;

// Case 1 with `line` added to its [branch.zc] table, written to a file of the given name.
std::string case1_with(const std::string& line, const std::string& name) {
  std::string text = slurp(fs::path(IBRSIM_SOURCE_DIR) / "cases/paper/case1.toml");
  const auto at = text.find("[branch.zc]\n");
  EXPECT_NE(at, std::string::npos);
  text.insert(at + 12, line + "\n");
  const fs::path p = temp_dir() / name;
  std::ofstream(p) << text;
  std::string quoted = "'";
  quoted += p.string();
  quoted += "'";
  return quoted;
}

TEST(TapsCli, BadTapValuesAreRefusedWithFileLineAndKey) {
  for (const auto& [line, expected] :
       {std::pair{"tap_ratio = -1.0", "branch.zc.tap_ratio: expected a positive number"},
        std::pair{"tap_ratio = 0.0", "branch.zc.tap_ratio: expected a positive number"},
        std::pair{"tap_ratio = nan", "branch.zc.tap_ratio: expected a finite number"},
        std::pair{"tap_ratio = 1e6", "branch.zc.tap_ratio: expected between 0.001 and 1000"},
        std::pair{"shift_deg = nan", "branch.zc.shift_deg: expected a finite number"},
        std::pair{"shift_deg = -95.0", "branch.zc.shift_deg: expected between -90 and 90"},
        std::pair{"tap = 1.05", "branch.zc.tap: unknown key"}}) {
    const CliRun r = ibrsim("simulate " + case1_with(line, "tap.toml") + " --out " +
                            (temp_dir() / "tap_out").string());
    EXPECT_EQ(r.code, 2) << line << ": " << r.err;
    // The line is the one after the table's header (line 19 of case1.toml).
    std::string where = "tap.toml:20: ";
    where += expected;
    EXPECT_NE(r.err.find(where), std::string::npos) << line << ": " << r.err;
  }
}

TEST(TapsCli, ATapAndAShiftRunInBothEngines) {
  const std::string out = " --out " + (temp_dir() / "tap_run").string();
  const std::string tapped = case1_with("tap_ratio = 1.05\nshift_deg = 10.0", "shifted.toml");
  for (const char* engine : {"rms", "emt"}) {
    std::string args = "simulate " + tapped + out + " --set simulation.t_end_s=0.15 --engine ";
    args += engine;
    const CliRun r = ibrsim(args);
    EXPECT_EQ(r.code, 0) << engine << ": " << r.err;
  }
}

TEST(TapsCli, TheSpiceExportRefusesTapsAndShifts) {
  const std::string base = paper("case1") + " --set converter.gfl.emt_model=ideal_current_source";
  for (const auto& [set, expected] : {std::pair{"branch.zc.tap_ratio=1.05",
                                                "branch.zc.tap_ratio: the ngspice netlist cannot "
                                                "express an off-nominal tap"},
                                      std::pair{"branch.zc.shift_deg=5",
                                                "branch.zc.shift_deg: the ngspice netlist cannot "
                                                "express a phase shifter"}}) {
    const CliRun r = ibrsim("export " + base + " --set " + set);
    EXPECT_EQ(r.code, 2) << set << ": " << r.err;
    EXPECT_NE(r.err.find(expected), std::string::npos) << r.err;
  }
  EXPECT_EQ(ibrsim("export " + base + " --set branch.zc.tap_ratio=1").code, 0);
}

}  // namespace
