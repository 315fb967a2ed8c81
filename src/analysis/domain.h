// `ibrsim domain`: the post-fault stability domain of the ideal converter in the (δ_c, ω_c) plane
// (Section IV-B, Fig. 12), by the trajectory-reverse method and by a grid of forward runs.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "analysis/pll_plane.h"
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
  double t_max_s = 20.0;              // forward runs: longest simulated time
  std::function<void(long done, long total)> progress;  // called from the calling thread
};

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
};

// The post-fault plane of the scenario's converter (impedance loads only; motors are refused).
PllPlane make_pll_plane(const Scenario& s, const GflConverterParams& conv);

// Throws InputError for a scenario the domain cannot be computed for (motors), NumericalError
// when there is no operating point.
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
