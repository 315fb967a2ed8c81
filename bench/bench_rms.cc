// RMS engine benchmarks: wall time per simulated second of the paper's cases, per strategy,
// with the number of integrator steps as a counter. Goal (issue 3): under 2 ms per simulated
// second on one core for Case 1. Run: make bench. It reports the median and the minimum of 5
// repetitions: this machine runs in phases tens of per cent apart.
#include <benchmark/benchmark.h>

#include "bench_common.h"

#include "emt/emt_engine.h"
#include "io/scenario.h"
#include "rms/rms_engine.h"
#include "studies/analyze.h"

namespace {

using namespace ibrsim;

Scenario paper(const char* name, const char* strategy) {
  return load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/" + name + ".toml",
                       {std::string("converter.gfl.lvrt.strategy=") + strategy});
}

// The RMS run of `s` per iteration, with its steps and simulated time as counters.
void run_rms(benchmark::State& state, const Scenario& s) {
  long steps = 0;
  for (auto _ : state) {
    const SimulationResult r = simulate_rms(s);
    steps = r.steps;
    benchmark::DoNotOptimize(r.summary);
  }
  state.counters["steps"] = static_cast<double>(steps);
  state.counters["sim_s"] = s.simulation.t_end_s;
}

void BM_Simulate(benchmark::State& state, const char* name, const char* strategy) {
  const Scenario s = paper(name, strategy);
  run_rms(state, s);
  // Wall time per simulated second, in ms.
  state.counters["ms_per_sim_s"] = benchmark::Counter(
      s.simulation.t_end_s * 1e-3,
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

void BM_Analyze(benchmark::State& state, const char* name) {
  const Scenario s = paper(name, "traditional");
  for (auto _ : state) benchmark::DoNotOptimize(analyze(s, {}).report);
}

// EMT: 1 s of Case 1 at 20 µs (50 000 steps). Goal (issue 5): under 50 ms, under 1 µs per step.
void BM_SimulateEmt(benchmark::State& state, const char* strategy) {
  const Scenario s = paper("case1", strategy);
  long steps = 0;
  for (auto _ : state) {
    const SimulationResult r = simulate_emt(s);
    steps = r.steps;
    benchmark::DoNotOptimize(r.summary);
  }
  state.counters["steps"] = static_cast<double>(steps);
  state.counters["us_per_step"] = benchmark::Counter(
      static_cast<double>(steps) * 1e-6,
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
// Case 4 (the modified IEEE 9-bus system: two machines with exciters, the converter, three
// motors), 1 s, from the power flow (included: what a run costs). Goals (issue #11): RMS
// ≤ 10 ms; EMT at 50 µs ≤ 100 ms. peak_rss_mb: the whole `ibrsim simulate` process's.
void BM_Case4(benchmark::State& state, const char* engine, const char* strategy) {
  const std::string file = std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/case4.toml";
  const std::vector<std::string> sets = {std::string("converter.gfl.lvrt.strategy=") + strategy,
                                         "simulation.t_end_s=1.0", "simulation.step_s=50e-6"};
  const Scenario s = load_scenario(file, sets);
  const bool emt = std::string(engine) == "emt";
  long steps = 0;
  for (auto _ : state) {
    const SimulationResult r = emt ? simulate_emt(s) : simulate_rms(s);
    steps = r.steps;
    benchmark::DoNotOptimize(r.summary);
  }
  state.counters["steps"] = static_cast<double>(steps);
  std::vector<std::string> args = {"simulate", file,    "--engine",
                                   engine,     "--out", "/tmp/ibrsim_bench_case4"};
  for (const auto& k : sets) {
    args.push_back("--set");
    args.push_back(k);
  }
  state.counters["peak_rss_mb"] = bench::cli_peak_rss_mb(args);
}
// Issue #26: Case 1's circuit (cases/examples/case1_slg.toml, 1 s) with its fault balanced
// ("abc") and line to ground ("ag"), the converter with balanced currents ("none") and with the
// negative-sequence law ("vde4120": the RMS engine's negative-sequence rows). Goals: the
// line-to-ground run at most 2x the balanced one in RMS, 1.2x in EMT.
void BM_Unbalanced(benchmark::State& state, const char* engine, const char* type, const char* law) {
  const Scenario s =
      load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case1_slg.toml",
                    {std::string("fault.f1.type=") + type,
                     std::string("converter.gfl.lvrt.negative_sequence=") + law});
  const bool emt = std::string(engine) == "emt";
  long steps = 0;
  for (auto _ : state) {
    const SimulationResult r = emt ? simulate_emt(s) : simulate_rms(s);
    steps = r.steps;
    benchmark::DoNotOptimize(r.summary);
  }
  state.counters["steps"] = static_cast<double>(steps);
}

BENCHMARK_CAPTURE(BM_Case4, rms_traditional, "rms", "traditional")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Case4, rms_decoupled, "rms", "decoupled")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Case4, emt_traditional, "emt", "traditional")->Apply(bench::in_ms_with_min);

// Scale (issue #11): case39 with two converters and eight machines, 10 s in RMS; case118 and
// case300 (54 and 69 classical machines), 3 s in RMS.
void BM_Example(benchmark::State& state, const char* name) {
  run_rms(state,
          load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/" + name + ".toml"));
}
BENCHMARK_CAPTURE(BM_Example, case39_converters_10s, "case39_converters")
    ->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Example, case118_3s, "case118_dynamic")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Example, case300_3s, "case300_dynamic")->Apply(bench::in_ms_with_min);

// Large systems (issue #25): the buses' (sparse) formulation. case2383wp (327 classical
// machines) for 3 s, goal ≤ 0.5 s; case_ACTIVSg10k (1 455 machines) for 20 s, goal ≤ 10 s; both
// from the power flow (included) with a fault of 0.05 s. peak_rss_mb: the whole `ibrsim
// simulate` process's. The per-step cost against the size: make bench-scaling.
void BM_Large(benchmark::State& state, const char* name) {
  const std::string file = std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/" + name + ".toml";
  run_rms(state, load_scenario(file));
  state.counters["peak_rss_mb"] =
      bench::cli_peak_rss_mb({"simulate", file, "--out", "/tmp/ibrsim_bench_large"});
}
BENCHMARK_CAPTURE(BM_Large, case2383wp_3s, "case2383wp_dynamic")
    ->Apply(bench::in_ms_with_min)
    ->Iterations(1);
BENCHMARK_CAPTURE(BM_Large, case_ACTIVSg10k_20s, "case_ACTIVSg10k_dynamic")
    ->Apply(bench::in_ms_with_min)
    ->Iterations(1);

BENCHMARK_CAPTURE(BM_SimulateEmt, case1_traditional, "traditional")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_SimulateEmt, case1_decoupled, "decoupled")->Apply(bench::in_ms_with_min);

BENCHMARK_CAPTURE(BM_Simulate, case1_traditional, "case1", "traditional")
    ->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Simulate, case1_decoupled, "case1", "decoupled")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Simulate, case2_traditional, "case2", "traditional")
    ->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Simulate, case3_traditional, "case3", "traditional")
    ->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Simulate, case3_decoupled, "case3", "decoupled")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Analyze, case1, "case1")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Analyze, case3, "case3")->Apply(bench::in_ms_with_min);

}  // namespace

BENCHMARK_CAPTURE(BM_Unbalanced, rms_abc, "rms", "abc", "none")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Unbalanced, rms_ag, "rms", "ag", "none")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Unbalanced, rms_ag_vde4120, "rms", "ag", "vde4120")
    ->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Unbalanced, emt_abc, "emt", "abc", "none")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Unbalanced, emt_ag, "emt", "ag", "none")->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Unbalanced, emt_ag_vde4120, "emt", "ag", "vde4120")
    ->Apply(bench::in_ms_with_min);

BENCHMARK_MAIN();
