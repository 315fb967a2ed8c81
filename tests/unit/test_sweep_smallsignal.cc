// Issue #27 (small-signal analysis) in sweeps: `study = "smallsignal"` gives the least damping
// ratio, the largest real part, the least-damped mode's frequency and stable or not at every
// point, the numbers of `small_signal` itself; a point without an on-fault equilibrium is a row
// that says so; a bad `at` is refused with the key.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "common.h"
#include "core/error.h"
#include "core/text.h"
#include "studies/smallsignal.h"
#include "studies/sweep.h"

namespace ibrsim {
namespace {

namespace fs = std::filesystem;
using test_support::paper;

std::string sweep_file(const std::string& name, const std::string& body) {
  const fs::path d = fs::temp_directory_path() / ("ibrsim_ss_sweep_" + std::to_string(::getpid()));
  fs::create_directories(d);
  const fs::path p = d / (name + ".toml");
  std::ofstream(p) << "scenario = \"" << IBRSIM_SOURCE_DIR << "/cases/paper/case1.toml\"\n" << body;
  return p.string();
}

std::string field(const SweepSpec& spec, const SweepRow& row, const std::string& column) {
  const auto cols = sweep_columns(spec);
  for (std::size_t i = 0; i < cols.size(); ++i)
    if (cols[i] == column) return row.fields[i];
  ADD_FAILURE() << "no column " << column;
  return "";
}

TEST(SweepSmallSignal, ColumnsAreTheStudysNumbers) {
  const SweepSpec spec = load_sweep(sweep_file("kp", R"(study = "smallsignal"
[axes]
"converter.gfl.pll.kp" = [10.0, 40.0]
)"));
  const auto cols = sweep_columns(spec);
  for (const char* c :
       {"least_damping_ratio", "max_real_part", "least_damped_frequency_hz", "stable"})
    EXPECT_NE(std::find(cols.begin(), cols.end(), c), cols.end()) << c;
  for (long i = 0; i < 2; ++i) {
    const SweepRow row = run_sweep_point(spec, i);
    ASSERT_EQ(row.status, "ok") << field(spec, row, "message");
    const Scenario s =
        paper("case1", {std::string("converter.gfl.pll.kp=") + (i == 0 ? "10.0" : "40.0")});
    const SmallSignalResult r = small_signal(s, {});
    const Mode& m = r.eigen.modes[static_cast<std::size_t>(r.least.front())];
    EXPECT_EQ(field(spec, row, "least_damping_ratio"), number_text(m.damping_ratio));
    EXPECT_EQ(field(spec, row, "least_damped_frequency_hz"), number_text(m.frequency_hz));
    EXPECT_EQ(field(spec, row, "max_real_part"), number_text(r.eigen.modes.front().lambda.real()));
    EXPECT_EQ(field(spec, row, "stable"), "true");
  }
  // More K_p, more damping of the PLL's pair (ζ ≈ K_p·√u_gd / 2√K_i).
  EXPECT_LT(std::stod(field(spec, run_sweep_point(spec, 0), "least_damping_ratio")),
            std::stod(field(spec, run_sweep_point(spec, 1), "least_damping_ratio")));
  // `stable` is text in the HDF5 copy, the three others numbers.
  const auto numeric = sweep_numeric_columns(spec);
  EXPECT_FALSE(numeric[std::find(cols.begin(), cols.end(), "stable") - cols.begin()]);
  EXPECT_TRUE(numeric[std::find(cols.begin(), cols.end(), "max_real_part") - cols.begin()]);
  EXPECT_EQ(sweep_fingerprint(spec)["options"]["at"], "pre_fault");
}

// Case 1's bolted fault leaves no on-fault equilibrium (δ_c moves for ever); a 100 Ω fault one.
TEST(SweepSmallSignal, NoEquilibriumIsARowThatSaysSo) {
  const SweepSpec spec = load_sweep(sweep_file("onfault", R"(study = "smallsignal"
[options]
at = "on_fault"
[axes]
"fault.f1.z_ohm" = [[0.0, 0.0], [100.0, 0.0]]
)"));
  const SweepRow bolted = run_sweep_point(spec, 0), remote = run_sweep_point(spec, 1);
  EXPECT_EQ(bolted.status, "ok");
  EXPECT_EQ(field(spec, bolted, "stable"), "no_equilibrium");
  EXPECT_EQ(field(spec, bolted, "max_real_part"), "");
  EXPECT_EQ(remote.status, "ok");
  EXPECT_NE(field(spec, remote, "max_real_part"), "");
}

TEST(SweepSmallSignal, BadAtIsRefusedWithTheKey) {
  try {
    load_sweep(sweep_file("badat", R"(study = "smallsignal"
[options]
at = "sometime"
[axes]
"converter.gfl.pll.kp" = [10.0]
)"));
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "options.at");
    EXPECT_NE(std::string(e.what()).find("pre_fault"), std::string::npos) << e.what();
  }
  // A time outside the run is the point's own input error: a row, not the end of the sweep.
  const SweepSpec spec = load_sweep(sweep_file("late", R"(study = "smallsignal"
[options]
at = "t=50"
[axes]
"converter.gfl.pll.kp" = [10.0]
)"));
  EXPECT_EQ(run_sweep_point(spec, 0).status, "input_error");
}

// The map of cases/studies: 5 gains × 14 SCRs; at K_p = 20 the PLL pair's damping falls as the
// SCR falls from 4 to 0.62, and SCR 0.55 has no steady state (a numerical_error row).
TEST(SweepSmallSignal, Case1PllScrMap) {
  const SweepSpec spec =
      load_sweep(std::string(IBRSIM_SOURCE_DIR) + "/cases/studies/case1_smallsignal_pll_scr.toml");
  ASSERT_EQ(sweep_size(spec), 70);
  double previous = 1.0;
  for (long k = 0; k < 12; ++k) {  // K_p = 20: the third level of five
    const SweepRow row = run_sweep_point(spec, 2 * 14 + k);
    ASSERT_EQ(row.status, "ok") << k;
    ASSERT_EQ(field(spec, row, "converter.gfl.pll.kp"), "20");
    const double zeta = std::stod(field(spec, row, "least_damping_ratio"));
    EXPECT_LT(zeta, previous) << k;
    previous = zeta;
    EXPECT_EQ(field(spec, row, "stable"), "true");
  }
  EXPECT_EQ(run_sweep_point(spec, 2 * 14 + 13).status, "numerical_error");
}

}  // namespace
}  // namespace ibrsim
