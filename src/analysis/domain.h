// `ibrsim domain`: the post-fault stability domain of the ideal converter in the (δ_c, ω_c) plane
// (Section IV-B, Fig. 12), by the trajectory-reverse method and by a grid of forward runs.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "analysis/pll_plane.h"
#include "core/text.h"
#include "io/scenario.h"

namespace ibrsim {

enum class DomainMethod { kReverse, kGrid, kBoth };

struct DomainOptions {
  std::string converter;  // default: the first
  DomainMethod method = DomainMethod::kReverse;
  double delta_half_width_deg = 180;  // window: δ_c0 ± this
  double omega_max_rad_s = 60;        // window: ω ∈ [−this, this]
  int grid_points = 201;              // per axis, for the grid method
  int raster = 500;                   // cells across δ (and across the window's ω) for the
                                      // reverse method's area
  int threads = 0;                    // 0: every core
  double t_max_s = 20.0;  // forward runs: longest simulated time, lengthened to ten time
                          // constants of the stable equilibrium's slowest eigenvalue
  std::function<void(long done, long total)> progress;  // called from the calling thread
  OptionNaming naming = OptionNaming::kCli;             // how errors name the options
};

// The largest integration budgets: RK4 steps of the grid's runs together (at most t_max_s each)
// and of one reverse branch. A PLL so fast that its steps exceed them is refused, not
// integrated with a step too coarse for it.
inline constexpr double kDomainGridStepBudget = 1e10;
inline constexpr double kDomainBranchStepBudget = 1e8;

struct DomainPoint {
  double delta_deg, omega_rad_s;
};

struct DomainResult {
  std::string strategy;
  DomainMethod method;
  double delta_min_deg, delta_max_deg, omega_min_rad_s, omega_max_rad_s;
  std::vector<PlaneEquilibrium> stable, unstable;  // in the window
  std::optional<double> area_reverse, area_grid;
  std::vector<std::vector<DomainPoint>> branches;  // reverse method: stable manifolds of saddles
  std::vector<std::vector<double>> grid;           // grid method: delta_deg, omega_rad_s, stable
  double step_s = 0.0;             // the forward runs' RK4 step (the reverse runs' is half)
  double t_max_s = 0.0;            // the forward runs' longest simulated time
  long grid_timed_out = 0;         // grid points still moving at t_max_s (counted unstable)
  std::vector<std::string> notes;  // what limits the result: undecided points, methods apart
};

// The post-fault plane of the scenario's converter (impedance loads only; motors are refused).
PllPlane make_pll_plane(const Scenario& s, const GflConverterParams& conv);

// Throws InputError for options out of range and for a scenario the domain cannot be computed
// for (motors, a first-order PLL, a PLL too fast for the step budget), NumericalError when there
// is no operating point.
DomainResult stability_domain(const Scenario& s, const DomainOptions& opt);

// The reverse-method domain as a lookup: whether a post-fault state (δ, ω) lies inside the region
// the separatrices enclose around the stable equilibrium (raster of `cells` across δ).
class DomainMask {
 public:
  explicit DomainMask(const DomainResult& d, int cells = 800);
  ~DomainMask();
  DomainMask(const DomainMask&) = delete;
  DomainMask& operator=(const DomainMask&) = delete;
  bool contains(double delta_deg, double omega_rad_s) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ibrsim
