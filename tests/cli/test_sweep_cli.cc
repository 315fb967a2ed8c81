// `ibrsim sweep` as a user runs it (issue #13): the table and the summary, a bad sweep file,
// Ctrl-C leaving a consistent partial table, and --resume computing only the missing points.
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "cli/cli_run.h"

namespace {

using namespace cli;

std::string q(const fs::path& p) {
  std::string out = "'";
  out += p.string();
  return out + "'";
}

fs::path sweep_file(const std::string& name, const std::string& body) {
  std::string text = "scenario = \"";
  text += IBRSIM_SOURCE_DIR;
  text += "/cases/paper/case1.toml\"\n";
  text += body;
  return write_scenario(name, text);
}

std::vector<std::string> rows_without_time(const fs::path& table) {
  std::ifstream in(table);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l.substr(0, l.rfind(',')));
  return out;
}

TEST(SweepCli, WritesTheTableAndSaysWhatHappened) {
  const fs::path f = sweep_file("sweep_ok.toml", R"(study = "simulate"
[axes]
"converter.gfl.lvrt.strategy" = ["traditional", "decoupled"]
"converter.gfl.pll.kp" = [20.0, -1.0]
)");
  const fs::path out = temp_dir() / "sweep_ok";
  const CliRun r = ibrsim("sweep " + q(f) + " --out " + q(out));
  ASSERT_EQ(r.code, 0) << r.err;  // failing points are rows, not the end of the sweep
  EXPECT_NE(r.out.find("rows written            4 (4 computed now, 0 kept by --resume)"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("failed (see message)    2"), std::string::npos) << r.out;
  const auto rows = rows_without_time(out / "results.csv");
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_EQ(rows[0].substr(0, 54), "point,converter.gfl.lvrt.strategy,converter.gfl.pll.kp");
  EXPECT_NE(rows[1].find("0,traditional,20,"), std::string::npos) << rows[1];
  EXPECT_NE(rows[2].find(",input_error,"), std::string::npos) << rows[2];
}

TEST(SweepCli, ABadSweepFileIsExitTwoWithItsLine) {
  const fs::path f =
      sweep_file("sweep_bad.toml", "study = \"cct\"\n[axes]\n\"converter.gfl.pll.kp\" = 3\n");
  const CliRun r = ibrsim("sweep " + q(f) + " --out " + q(temp_dir() / "sweep_bad"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("sweep_bad.toml:4: axes.converter.gfl.pll.kp: expected a list"),
            std::string::npos)
      << r.err;
}

// Ctrl-C: the running points finish and are written, the exit code is 130 and the table a
// prefix of the sweep; --resume computes only the rest, and the table then equals one run's.
TEST(SweepCli, InterruptedByCtrlCThenResumed) {
  const fs::path f = sweep_file("sweep_int.toml", R"(study = "simulate"
[options]
engine = "emt"
[axes]
"converter.gfl.pll.kp" = { from = 10.0, to = 40.0, num = 60 }
"converter.gfl.lvrt.k_q" = [1.5, 2.0]
)");
  const fs::path whole = temp_dir() / "sweep_whole", part = temp_dir() / "sweep_part";
  ASSERT_EQ(ibrsim("sweep " + q(f) + " --out " + q(whole)).code, 0);
  // Interrupt once a few rows are in the table.
  const std::string table = q(part / "results.csv");
  const CliRun r = shell("rm -rf " + q(part) + "; " + binary() + " sweep " + q(f) + " --out " +
                         q(part) + " & pid=$!; n=0; while [ \"$(cat " + table +
                         " 2>/dev/null | wc -l)\" -lt 4 ] && [ $n -lt 3000 ]; do sleep 0.01; "
                         "n=$((n+1)); done; kill -INT $pid; wait $pid");
  ASSERT_EQ(r.code, 130) << r.out << r.err;
  EXPECT_NE(r.err.find("run again with --resume"), std::string::npos) << r.err;
  const auto partial = rows_without_time(part / "results.csv");
  const auto full = rows_without_time(whole / "results.csv");
  ASSERT_LT(partial.size(), full.size());
  EXPECT_EQ(partial, std::vector<std::string>(full.begin(), full.begin() + partial.size()));
  const CliRun resumed = ibrsim("sweep " + q(f) + " --out " + q(part) + " --resume");
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  EXPECT_NE(resumed.out.find(std::to_string(120 - (partial.size() - 1)) + " computed now, " +
                             std::to_string(partial.size() - 1) + " kept by --resume"),
            std::string::npos)
      << resumed.out;
  EXPECT_EQ(rows_without_time(part / "results.csv"), full);
}

}  // namespace
