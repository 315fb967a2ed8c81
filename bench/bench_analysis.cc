// Stability-domain and CCT benchmarks (issue 4 goals: `domain --method reverse` under 50 ms,
// `cct` on the ideal Case 2 under 0.2 s, `domain --method grid` at 201 × 201 under 5 s on two
// cores).
#include <string>

#include <benchmark/benchmark.h>

#include "bench_common.h"

#include "analysis/domain.h"
#include "io/scenario.h"
#include "network/thevenin.h"
#include "studies/cct.h"

namespace {

using namespace ibrsim;

Scenario load(const char* name, std::vector<std::string> sets) {
  return load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/" + name + ".toml", sets);
}

void BM_Domain(benchmark::State& state, const char* strategy, DomainMethod method) {
  const Scenario s = load("fig12", {std::string("converter.gfl.lvrt.strategy=") + strategy});
  DomainOptions o;
  o.method = method;
  double area = 0;
  for (auto _ : state) {
    const DomainResult r = stability_domain(s, o);
    area = r.area_reverse ? *r.area_reverse : *r.area_grid;
  }
  state.counters["area_fraction"] = area;
}

void BM_CctIdealCase2(benchmark::State& state, const char* strategy) {
  const Scenario s = load(
      "case2", {"converter.gfl.pll.kp=20", std::string("converter.gfl.lvrt.strategy=") + strategy,
                "converter.gfl.dynamics.measurement_tau_s=0",
                "converter.gfl.dynamics.current_tau_s=0", "converter.gfl.dynamics.delay_s=0"});
  CctOptions o;
  int sims = 0;
  double cct = 0;
  for (auto _ : state) {
    const CctResult r = critical_clearing_time(s, o);
    sims = r.simulations;
    cct = r.cct_s.value_or(-1.0);
  }
  state.counters["simulations"] = sims;
  state.counters["cct_s"] = cct;
}

// The Thevenin equivalent at the end of an N-section ladder (series and shunt impedance at every
// bus): the sparse reduction of network/thevenin.h (a dense LU took over a minute at 3 000).
void BM_TheveninLadder(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  Network net;
  net.add_bus("b0");
  net.sources.push_back({"grid", 0, Complex(1.0, 0.0), Complex(0.0, 0.0)});
  for (int k = 1; k <= n; ++k) {
    std::string b = "b", l = "l", sh = "s";
    b += std::to_string(k);
    l += std::to_string(k);
    sh += std::to_string(k);
    net.add_bus(b);
    net.branches.push_back({l, static_cast<std::size_t>(k - 1), static_cast<std::size_t>(k),
                            Complex(0.001, 0.01), 0.0});
    net.shunts.push_back({sh, static_cast<std::size_t>(k), Complex(50.0, 20.0)});
  }
  for (auto _ : state) benchmark::DoNotOptimize(thevenin_at(net, static_cast<std::size_t>(n)));
}

BENCHMARK(BM_TheveninLadder)->Arg(300)->Arg(3000)->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Domain, reverse_traditional, "traditional", DomainMethod::kReverse)
    ->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Domain, reverse_decoupled, "decoupled", DomainMethod::kReverse)
    ->Apply(bench::in_ms_with_min);
BENCHMARK_CAPTURE(BM_Domain, grid201_traditional, "traditional", DomainMethod::kGrid)
    ->Apply(bench::in_ms_with_min)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_CctIdealCase2, traditional, "traditional")
    ->Apply(bench::in_ms_with_min)
    ->UseRealTime();

}  // namespace
