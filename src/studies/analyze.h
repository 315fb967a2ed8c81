// `ibrsim analyze`: the Section II–III analysis of one converter in a scenario, as JSON.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/text.h"
#include "io/scenario.h"

namespace ibrsim {

struct SurfaceGrid {
  double u_min_pu = 0.0, u_max_pu = 1.2;
  int u_points = 121;
  double theta_min_deg = -180.0, theta_max_deg = 180.0;
  int theta_points = 73;
};

struct AnalyzeOptions {
  std::string converter;           // empty: the first converter
  std::string fault;               // empty: the first fault
  std::vector<double> delta_degs;  // PLL angles at which to list the post-fault equilibria
  bool surface = false;            // fill AnalysisResult::surface (Fig. 3)
  SurfaceGrid grid;
  bool phase_diagram = false;  // fill AnalysisResult::phase_diagram (Figs. 6–8)
  // Draw the post-fault vectors at this PLL angle instead of the computed clearing angle (the
  // paper's figures are drawn at stated angles: 130°, −80°, −156.01°).
  std::optional<double> phase_delta_deg;
  OptionNaming naming = OptionNaming::kCli;  // how errors name the options
};

struct AnalysisResult {
  nlohmann::json report;                          // what `analyze` prints
  std::vector<std::string> surface_header;        // u_pu, theta_v_deg, p_actual_pu, ...
  std::vector<std::vector<double>> surface_rows;  // system base
  nlohmann::json phase_diagram;
};

// Throws InputError for a missing converter/fault name or an unusable network, NumericalError
// when there is no pre-fault operating point.
AnalysisResult analyze(const Scenario& scenario, const AnalyzeOptions& options);

}  // namespace ibrsim
