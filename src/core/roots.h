// Scalar root finding for the piecewise-smooth equations of the analysis layer.
#pragma once

#include <functional>
#include <optional>
#include <vector>

namespace ibrsim {

// Brent's method on [a, b] with f(a)·f(b) <= 0. Returns the root to within `x_tol`.
double brent_root(const std::function<double(double)>& f, double a, double b, double x_tol = 1e-12,
                  int max_iter = 200);

// Every sign change of f on [a, b], located by sampling `samples` sub-intervals and refining
// each bracket with Brent. Roots at which f touches zero without changing sign are found only
// when they fall on a sample point. `breakpoints` (kinks of f) are added to the sample set.
std::vector<double> all_roots(const std::function<double(double)>& f, double a, double b,
                              int samples = 400, const std::vector<double>& breakpoints = {},
                              double x_tol = 1e-12);

}  // namespace ibrsim
