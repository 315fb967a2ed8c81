// `ibrsim sweep` (studies/sweep.h): the points of a sweep file, the table, failing points,
// interruption and --resume, and the same numbers whatever the thread count.
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "common.h"
#include "core/error.h"
#include "io/hdf5_table.h"
#include "studies/sweep.h"

namespace ibrsim {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("ibrsim_sweep_" + std::to_string(::getpid()));
    fs::create_directories(p);
    return p;
  }();
  return d;
}

// Writes a sweep file beside nothing: the scenario is given by its absolute path.
std::string sweep_file(const std::string& name, const std::string& body,
                       const std::string& scenario = "paper/case1.toml") {
  const fs::path p = temp_dir() / (name + ".toml");
  std::ofstream(p) << "scenario = \"" << IBRSIM_SOURCE_DIR << "/cases/" << scenario << "\"\n"
                   << body;
  return p.string();
}

std::string refusal(const std::string& path) {
  try {
    load_sweep(path);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << path << " was accepted";
  return {};
}

std::vector<std::string> lines_of(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// The table without its last column (run_time_s, a wall time).
std::vector<std::string> numbers_of(const fs::path& p) {
  auto lines = lines_of(p);
  for (auto& l : lines) l = l.substr(0, l.rfind(','));
  return lines;
}

TEST(Sweep, AProductVariesTheLastAxisFastestInFileOrder) {
  const SweepSpec s = load_sweep(sweep_file("product", R"(study = "analyze"
[axes]
"converter.gfl.pll.kp" = { from = 10.0, to = 40.0, num = 4 }
"branch.zc.z_pu" = [[0.1, 0.1], [0.1, 0.2]]
"converter.gfl.lvrt.strategy" = ["traditional", "decoupled"]
)"));
  ASSERT_EQ(s.axes.size(), 3u);
  EXPECT_EQ(s.axes[0].key, "converter.gfl.pll.kp");  // the file's order, not toml++'s sorted one
  ASSERT_EQ(axis_levels(s.axes[0]), 4);
  for (long k = 0; k < 4; ++k) EXPECT_EQ(axis_level(s.axes[0], k), std::to_string(10 * (k + 1)));
  EXPECT_EQ(s.axes[1].values, (std::vector<std::string>{"[0.1, 0.1]", "[0.1, 0.2]"}));
  EXPECT_EQ(sweep_size(s), 16);
  EXPECT_EQ(sweep_point_values(s, 0),
            (std::vector<std::string>{"10", "[0.1, 0.1]", "\"traditional\""}));
  EXPECT_EQ(sweep_point_values(s, 1),
            (std::vector<std::string>{"10", "[0.1, 0.1]", "\"decoupled\""}));
  EXPECT_EQ(sweep_point_values(s, 2),
            (std::vector<std::string>{"10", "[0.1, 0.2]", "\"traditional\""}));
  EXPECT_EQ(sweep_point_values(s, 15),
            (std::vector<std::string>{"40", "[0.1, 0.2]", "\"decoupled\""}));
  const auto cols = sweep_columns(s);
  EXPECT_EQ(cols.front(), "point");
  EXPECT_EQ(cols[1], "converter.gfl.pll.kp");
  EXPECT_EQ(std::vector<std::string>(cols.end() - 3, cols.end()),
            (std::vector<std::string>{"status", "message", "run_time_s"}));
}

TEST(Sweep, LogRangesZipAndDottedKeysWrittenAsTables) {
  const SweepSpec s = load_sweep(sweep_file("zip", R"(study = "analyze"
combine = "zip"
[axes]
converter.gfl.pll.ki = { from = 100.0, to = 10000.0, num = 3, scale = "log" }
converter.gfl.pll.kp = [5, 10, 20]
)"));
  ASSERT_EQ(s.axes.size(), 2u);
  EXPECT_EQ(s.axes[0].key, "converter.gfl.pll.ki");
  EXPECT_EQ(axis_level(s.axes[0], 0), "100");
  EXPECT_EQ(axis_level(s.axes[0], 1), "1000");  // 100·100^(1/2), exact through pow
  EXPECT_EQ(axis_level(s.axes[0], 2), "10000");
  EXPECT_EQ(sweep_size(s), 3);
  EXPECT_EQ(sweep_point_values(s, 2)[1], "20");
}

TEST(Sweep, LatinHypercubeSamplesOnePointPerStratumAndRepeats) {
  const std::string file = sweep_file("lhs", R"(study = "analyze"
[sampling]
method = "lhs"
points = 50
seed = 7
[axes]
"converter.gfl.pll.kp" = { from = 10.0, to = 60.0 }
"converter.gfl.pll.ki" = { from = 100.0, to = 1000.0, scale = "log" }
)");
  const SweepSpec s = load_sweep(file), again = load_sweep(file);
  ASSERT_EQ(sweep_size(s), 50);
  std::set<int> kp_strata, ki_strata;
  for (long i = 0; i < 50; ++i) {
    const auto v = sweep_point_values(s, i);
    EXPECT_EQ(v, sweep_point_values(again, i));  // seeded: the same points every time
    const double kp = std::stod(v[0]), ki = std::stod(v[1]);
    ASSERT_GE(kp, 10.0);
    ASSERT_LT(kp, 60.0);
    ASSERT_GE(ki, 100.0);
    ASSERT_LT(ki, 1000.0);
    kp_strata.insert(static_cast<int>((kp - 10.0) / 50.0 * 50));
    ki_strata.insert(static_cast<int>(std::log(ki / 100.0) / std::log(10.0) * 50));
  }
  EXPECT_EQ(kp_strata.size(), 50u);  // every stratum once
  EXPECT_EQ(ki_strata.size(), 50u);
}

TEST(Sweep, BadSweepFilesAreRefusedWithLineAndKey) {
  EXPECT_NE(
      refusal(sweep_file("noaxes", "study = \"cct\"\n")).find("axes: a sweep needs an [axes]"),
      std::string::npos);
  EXPECT_NE(refusal(sweep_file("study", "study = \"cc\"\n[axes]\n\"a.b\" = [1]\n")).find("study"),
            std::string::npos);
  const std::string num = refusal(sweep_file(
      "num", "[axes]\n\"converter.gfl.pll.kp\" = { from = 1.0, to = 2.0, num = 0.5 }\n"));
  EXPECT_NE(num.find(":3: axes.converter.gfl.pll.kp.num: expected a whole number"),
            std::string::npos)
      << num;
  EXPECT_NE(refusal(sweep_file("zipbad",
                               "combine = \"zip\"\n[axes]\n\"converter.gfl.pll.kp\" = "
                               "[1, 2]\n\"converter.gfl.pll.ki\" = [1]\n"))
                .find("one length"),
            std::string::npos);
  // A misspelt key fails at once, named by its --set, not at every row.
  const std::string typo =
      refusal(sweep_file("typo", "[axes]\n\"converter.gfl.pll.kpp\" = [1, 2]\n"));
  EXPECT_NE(typo.find("--set converter.gfl.pll.kpp=1"), std::string::npos) << typo;
  EXPECT_NE(typo.find("first point of the sweep"), std::string::npos) << typo;
  EXPECT_NE(
      refusal(sweep_file("unknown",
                         "[axes]\n\"converter.gfl.pll.kp\" = [1]\n[options]\nengin = \"rms\"\n"))
          .find("options.engin: unknown key"),
      std::string::npos);
  EXPECT_NE(refusal(sweep_file("log",
                               "[axes]\n\"converter.gfl.pll.kp\" = { from = 0.0, to = 2.0, num = "
                               "3, scale = \"log\" }\n"))
                .find("a log range needs"),
            std::string::npos);
  // Options a study would refuse at every point are refused once, here.
  const std::string axis = "[axes]\n\"converter.gfl.pll.kp\" = [10, 20]\n";
  const std::string crit = refusal(
      sweep_file("criterion", "study = \"cct\"\n" + axis + "[options]\ncriterion = \"lvrt\"\n"));
  EXPECT_NE(crit.find(":5: options.criterion: unknown criterion \"lvrt\""), std::string::npos)
      << crit;
  EXPECT_NE(refusal(sweep_file("probes", "study = \"cct\"\n" + axis + "[options]\nprobes = 0\n"))
                .find("options.probes: expected a whole number from 1 to 64"),
            std::string::npos);
  EXPECT_NE(refusal(sweep_file("conv", axis + "[options]\nconverter = \"gf\"\n"))
                .find("options.converter: no converter named \"gf\""),
            std::string::npos);
  EXPECT_NE(refusal(sweep_file("fault", axis + "[options]\nfault = \"f9\"\n"))
                .find("options.fault: the scenario has no fault named \"f9\""),
            std::string::npos);
  // A power-flow study needs a scenario built on a MATPOWER case, and the others refuse one.
  EXPECT_NE(refusal(sweep_file("pf", "study = \"powerflow\"\n" + axis))
                .find("needs a scenario with [network] matpower"),
            std::string::npos);
  EXPECT_NE(refusal(sweep_file("dyn", "study = \"cct\"\n[axes]\n\"network.load_scale\" = [1, 2]\n",
                               "examples/case9_powerflow.toml"))
                .find("`cct` needs a dynamic model of every generator"),
            std::string::npos);
}

// A failing point is a row with its status and message; the others are computed.
TEST(Sweep, FailingPointsAreRowsAndTheSweepFinishes) {
  const SweepSpec s = load_sweep(sweep_file("failing", R"(study = "simulate"
set = ["simulation.t_end_s=0.4"]
[axes]
"branch.zc.b_pu" = [0.0, 300.0]
"converter.gfl.pll.kp" = [20.0, -5.0]
)"));
  const fs::path out = temp_dir() / "failing_out";
  const SweepSummary r = run_sweep(s, out.string(), {});
  EXPECT_EQ(r.points, 4);
  EXPECT_EQ(r.written, 4);
  EXPECT_FALSE(r.interrupted);
  const auto rows = lines_of(out / "results.csv");
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_NE(rows[1].find(",ok,"), std::string::npos) << rows[1];
  EXPECT_NE(rows[2].find(",input_error,"), std::string::npos) << rows[2];  // K_p < 0
  EXPECT_NE(rows[2].find("converter.gfl.pll.kp"), std::string::npos) << rows[2];
  EXPECT_NE(rows[3].find(",numerical_error,"), std::string::npos) << rows[3];  // anti-aligned
  EXPECT_EQ(r.failed, 3);
}

TEST(Sweep, TheSameNumbersWhateverTheThreadCount) {
  const SweepSpec s = load_sweep(sweep_file("threads", R"(study = "cct"
[options]
tol_s = 1e-3
[axes]
"converter.gfl.pll.kp" = { from = 10.0, to = 40.0, num = 3 }
"converter.gfl.pll.ki" = [100.0, 400.0]
)",
                                            "paper/case2.toml"));
  SweepOptions one, four;
  one.threads = 1;
  four.threads = 4;
  run_sweep(s, (temp_dir() / "t1").string(), one);
  run_sweep(s, (temp_dir() / "t4").string(), four);
  const auto a = numbers_of(temp_dir() / "t1" / "results.csv");
  EXPECT_EQ(a.size(), 7u);
  EXPECT_EQ(a, numbers_of(temp_dir() / "t4" / "results.csv"));
}

// Interrupted after 3 rows, the table is a prefix of the sweep; --resume computes only the
// rest, also after a torn last line, and the result equals an uninterrupted run's.
TEST(Sweep, InterruptedThenResumedEqualsOneRun) {
  const SweepSpec s = load_sweep(sweep_file("resume", R"(study = "analyze"
[axes]
"converter.gfl.pll.kp" = { from = 10.0, to = 50.0, num = 9 }
"converter.gfl.lvrt.k_q" = [1.5, 2.5]
)"));
  const fs::path whole = temp_dir() / "resume_whole", part = temp_dir() / "resume_part";
  run_sweep(s, whole.string(), {});
  std::atomic<bool> stop{false};
  SweepOptions o;
  o.threads = 2;
  o.stop = &stop;
  o.progress = [&](long done, long) {
    if (done >= 3) stop = true;
  };
  const SweepSummary first = run_sweep(s, part.string(), o);
  EXPECT_TRUE(first.interrupted);
  EXPECT_GE(first.written, 3);
  EXPECT_LT(first.written, 18);
  EXPECT_EQ(lines_of(part / "results.csv").size(), static_cast<std::size_t>(first.written) + 1);
  EXPECT_FALSE(fs::exists(part / "results.h5"));  // the columnar copy is of complete tables
  // Tear the last line, as a kill in the middle of a write would.
  {
    const auto size = fs::file_size(part / "results.csv");
    fs::resize_file(part / "results.csv", size - 5);
  }
  SweepOptions resume;
  resume.resume = true;
  const SweepSummary second = run_sweep(s, part.string(), resume);
  EXPECT_EQ(second.resumed, first.written - 1);  // the torn row is computed again
  EXPECT_EQ(second.computed, 18 - second.resumed);
  EXPECT_FALSE(second.interrupted);
  EXPECT_EQ(numbers_of(part / "results.csv"), numbers_of(whole / "results.csv"));
  EXPECT_EQ(fs::exists(part / "results.h5"), hdf5_available());
  // A table of another sweep is not resumed into.
  const SweepSpec other = load_sweep(sweep_file("other", R"(study = "analyze"
[axes]
"converter.gfl.pll.kp" = [11.0, 12.0]
"converter.gfl.lvrt.k_q" = [1.5, 2.5]
)"));
  EXPECT_THROW(run_sweep(other, part.string(), resume), InputError);
}

}  // namespace
}  // namespace ibrsim
