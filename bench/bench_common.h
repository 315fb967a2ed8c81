// What every benchmark registration shares: milliseconds, and with repetitions (make bench)
// the minimum — the least disturbed run on a shared machine — besides the median and the mean.
#pragma once

#include <algorithm>
#include <vector>

#include <benchmark/benchmark.h>

namespace ibrsim::bench {

inline void in_ms_with_min(benchmark::internal::Benchmark* b) {
  b->Unit(benchmark::kMillisecond)->ComputeStatistics("min", [](const std::vector<double>& v) {
    return *std::min_element(v.begin(), v.end());
  });
}

}  // namespace ibrsim::bench
