// What a time-domain engine returns: the sampled series of every device (sim/outputs.h), the
// §6 metrics per converter and per fault, and the run's statistics. The same for every engine.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/timeseries.h"

namespace ibrsim {

struct SimulationResult {
  std::string engine;     // "rms" | "emt"
  std::string converter;  // the converter of the top-level metrics and unprefixed columns
  TimeSeries series;
  // The columns of `series` written to files and returned to Python (indices); empty: all. The
  // others are kept for the summary (sim/outputs.h, OutputLayout::recorded).
  std::vector<std::size_t> written_columns;
  nlohmann::json summary;             // SPEC.md §6 metrics + engine, steps
  std::vector<std::string> events;    // "t = 0.100000 s: fault f1 applied", ...
  std::vector<std::string> warnings;  // what the user should know about the run's validity
  TimeSeries waveforms;  // EMT only, on request: t_s, the converter's bus v_a..v_c and its
                         // injected i_a..i_c (instantaneous pu)
  long steps = 0;
  double wall_time_s = 0.0;  // not in `summary`: the same input gives byte-identical files
  // Of wall_time_s, the time before the first step (RMS engine: the power flow, the steady
  // state, the set-up of the solver); 0 where the engine does not measure it.
  double setup_s = 0.0;
};

}  // namespace ibrsim
