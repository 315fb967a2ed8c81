// Small-signal analysis of large systems (issue #27): the Polish 2383-bus case with 327
// classical machines (654 states, 5420 variables), the 10 least-damped modes by the dense
// eigen-solve of the reduced A (the default below 2000 states), by shift-and-invert at the scan
// of shifts along the imaginary axis (the default above), and by one shift; the goal is 5 s
// for the 10 least-damped modes. Each includes the power flow, the steady state and the
// linearisation (as `ibrsim smallsignal` does).
#include <string>

#include <benchmark/benchmark.h>

#include "bench_common.h"

#include "io/scenario.h"
#include "studies/smallsignal.h"

namespace {

using namespace ibrsim;

void BM_SmallSignalCase2383wp(benchmark::State& state, const char* how) {
  const Scenario s =
      load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case2383wp_dynamic.toml", {});
  SmallSignalOptions o;
  o.modes = 10;
  if (std::string(how) == "scan") o.dense_max_states = 0;
  if (std::string(how) == "one_shift") o.sigma = "-0.1+17j";
  double zeta = 0.0;
  for (auto _ : state) {
    const SmallSignalResult r = small_signal(s, o);
    zeta = r.eigen.modes[static_cast<std::size_t>(r.least.front())].damping_ratio;
  }
  state.counters["least_damping_ratio"] = zeta;
}

BENCHMARK_CAPTURE(BM_SmallSignalCase2383wp, dense, "dense")
    ->Apply(bench::in_ms_with_min)
    ->UseRealTime()
    ->Iterations(1);
BENCHMARK_CAPTURE(BM_SmallSignalCase2383wp, scan, "scan")
    ->Apply(bench::in_ms_with_min)
    ->UseRealTime()
    ->Iterations(1);
BENCHMARK_CAPTURE(BM_SmallSignalCase2383wp, one_shift, "one_shift")
    ->Apply(bench::in_ms_with_min)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
