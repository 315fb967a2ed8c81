// Sweep benchmarks (issue #13 goals): a 200-point CCT sweep on 1 and 2 threads (speed-up at
// least 1.8x), the overhead per point beyond the study itself (at most 1 ms), and the peak
// memory of a cheap sweep (`analyze`) from 1 000 to 100 000 points (flat).
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>

#include <benchmark/benchmark.h>

#include "bench_common.h"

#include "io/scenario.h"
#include "studies/analyze.h"
#include "studies/sweep.h"

namespace {

using namespace ibrsim;
namespace fs = std::filesystem;

std::string sweep_file(const std::string& name, const std::string& body) {
  const fs::path p = fs::temp_directory_path() / ("ibrsim_bench_" + name + ".toml");
  std::ofstream(p) << "scenario = \"" << IBRSIM_SOURCE_DIR << "/cases/paper/" << body;
  return p.string();
}

std::string out_dir(const std::string& name) {
  return (fs::temp_directory_path() / ("ibrsim_bench_" + name)).string();
}

// 200 CCTs of Case 2 over (K_p, K_i).
void BM_SweepCct200(benchmark::State& state) {
  const SweepSpec spec =
      load_sweep(std::string(IBRSIM_SOURCE_DIR) + "/cases/studies/bench_case2_cct200.toml");
  SweepOptions o;
  o.threads = static_cast<int>(state.range(0));
  for (auto _ : state) run_sweep(spec, out_dir("cct200"), o);
  state.counters["points"] = static_cast<double>(sweep_size(spec));
}

// `analyze` of Case 1 at N points through the sweep, against N direct calls: the difference per
// point is the sweep's own cost (parsing the base text with the point's overrides, the row).
void BM_SweepOverheadPerPoint(benchmark::State& state) {
  const SweepSpec spec = load_sweep(sweep_file("overhead", R"(case1.toml"
study = "analyze"
[axes]
"converter.gfl.pll.kp" = { from = 10.0, to = 40.0, num = 500 }
)"));
  const Scenario s = load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/case1.toml");
  SweepOptions o;
  o.threads = 1;
  double overhead_ms = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < 500; ++i) benchmark::DoNotOptimize(analyze(s, {}));
    const auto t1 = std::chrono::steady_clock::now();
    run_sweep(spec, out_dir("overhead"), o);
    const auto t2 = std::chrono::steady_clock::now();
    overhead_ms = (std::chrono::duration<double, std::milli>(t2 - t1).count() -
                   std::chrono::duration<double, std::milli>(t1 - t0).count()) /
                  500.0;
  }
  state.counters["overhead_ms_per_point"] = overhead_ms;
}

// Peak memory after an `analyze` sweep of N points (the process's high-water mark: run the
// small sweep first).
void BM_SweepMemory(benchmark::State& state) {
  const long n = state.range(0);
  const SweepSpec spec = load_sweep(sweep_file("memory" + std::to_string(n), R"(case1.toml"
study = "analyze"
[axes]
"converter.gfl.pll.kp" = { from = 10.0, to = 40.0, num = )" + std::to_string(n) + " }\n"));
  for (auto _ : state) run_sweep(spec, out_dir("memory"), {});
  state.counters["max_rss_mb"] = bench::max_rss_mb();
}

}  // namespace

BENCHMARK(BM_SweepCct200)->Arg(1)->Arg(2)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);
BENCHMARK(BM_SweepOverheadPerPoint)->Iterations(1)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SweepMemory)
    ->Arg(1000)
    ->Arg(100000)
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);
