// The AC power flow (make bench): read and solve case118 and case2383wp from the case's
// voltages and from a flat start, and the peak memory of `ibrsim powerflow` on each (a process
// of its own, so the number is the user's).
#include <string>

#include <benchmark/benchmark.h>

#include "bench_common.h"
#include "io/matpower.h"
#include "network/powerflow.h"

namespace {

using namespace ibrsim;

std::string case_file(const std::string& name) {
  return std::string(IBRSIM_SOURCE_DIR) + "/cases/matpower/" + name + ".m";
}

const char* kCases[] = {"case118", "case2383wp"};

// Arg 0: the case; arg 1: 1 for a flat start.
void BM_PowerFlow(benchmark::State& state) {
  const std::string name = kCases[state.range(0)];
  const PowerSystemCase c = read_matpower_case(case_file(name));
  PowerFlowOptions o;
  o.flat_start = state.range(1) != 0;
  int iterations = 0;
  for (auto _ : state) {
    const PowerFlowResult r = solve_power_flow(c, o);
    if (!r.converged) state.SkipWithError("did not converge");
    iterations = r.iterations;
  }
  state.SetLabel(name + (o.flat_start ? " flat start" : " case start"));
  state.counters["newton_iterations"] = iterations;
}

void BM_ReadMatpowerCase(benchmark::State& state) {
  const std::string name = kCases[state.range(0)];
  for (auto _ : state) benchmark::DoNotOptimize(read_matpower_case(case_file(name)));
  state.SetLabel(name);
}

// The whole `ibrsim powerflow CASE --json` process: wall time and peak resident set.
void BM_PowerFlowProcess(benchmark::State& state) {
  const std::string name = kCases[state.range(0)];
  double rss = 0.0;
  for (auto _ : state) rss = bench::cli_peak_rss_mb({"powerflow", case_file(name), "--json"});
  if (rss < 0.0) state.SkipWithError("ibrsim powerflow failed");
  state.SetLabel(name);
  state.counters["peak_rss_mb"] = rss;
}

}  // namespace

BENCHMARK(BM_PowerFlow)
    ->Args({0, 0})
    ->Args({0, 1})
    ->Args({1, 0})
    ->Args({1, 1})
    ->Apply(ibrsim::bench::in_ms_with_min);
BENCHMARK(BM_ReadMatpowerCase)->Arg(0)->Arg(1)->Apply(ibrsim::bench::in_ms_with_min);
BENCHMARK(BM_PowerFlowProcess)->Arg(0)->Arg(1)->UseRealTime()->Apply(ibrsim::bench::in_ms_with_min);
