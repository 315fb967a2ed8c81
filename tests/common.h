// Helpers shared by the test suites: the paper's case files, a file's text, summary metrics, and
// the time-series measures the paper's claims are stated in.
#pragma once

#include <algorithm>
#include <cmath>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "core/simulation_result.h"
#include "io/scenario.h"
#include "sim/device_set.h"
#include "sim/ports.h"
#include "sim/steady_state.h"

namespace ibrsim::test_support {

inline Scenario paper(const std::string& name, const std::vector<std::string>& sets = {}) {
  return load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/" + name + ".toml", sets);
}

// The pre-fault operating point of a scenario's first converter.
struct ConverterOperatingPoint {
  Complex v;  // its bus voltage
  double delta_deg;
};
inline ConverterOperatingPoint steady_converter(const Scenario& s) {
  DeviceSet d = make_devices(s);
  PortNetwork ports(s, d.buses());
  const SteadyState ss = solve_steady_state(d, ports);
  return {ss.v_node[ports.port_of_device(0)], rad_to_deg(d.converters.front()->delta0_rad())};
}

inline std::string read_text_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline double metric(const SimulationResult& r, const char* key) {
  return r.summary[key].get<double>();
}

// Time after clearing until U_c stays within ±band of its pre-fault value (none: never).
inline std::optional<double> settle_time(const SimulationResult& r, double clearing, double band) {
  const std::size_t t = r.series.col("t_s"), u = r.series.col("u_pu");
  const double u0 = r.series.rows.front()[u];
  std::optional<double> last_out;
  for (const auto& row : r.series.rows)
    if (row[t] > clearing && std::fabs(row[u] - u0) > band) last_out = row[t];
  if (!last_out) return 0.0;
  if (*last_out >= r.series.rows.back()[t] - 1e-9) return std::nullopt;
  return *last_out - clearing;
}

// Minimum of a column over (from, to].
inline double min_between(const SimulationResult& r, const char* col, double from, double to) {
  const std::size_t t = r.series.col("t_s"), c = r.series.col(col);
  double m = 1e300;
  for (const auto& row : r.series.rows)
    if (row[t] > from && row[t] <= to) m = std::min(m, row[c]);
  return m;
}

}  // namespace ibrsim::test_support
