#include "core/roots.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "core/error.h"

namespace ibrsim {

double brent_root(const std::function<double(double)>& f, double a, double b, double x_tol,
                  int max_iter) {
  double fa = f(a), fb = f(b);
  if (fa == 0.0) return a;
  if (fb == 0.0) return b;
  IBRSIM_CHECK(fa * fb < 0.0, "brent_root needs a bracketing interval");
  double c = a, fc = fa, d = b - a, e = d;
  for (int iter = 0; iter < max_iter; ++iter) {
    if (fb * fc > 0.0) {
      c = a;
      fc = fa;
      d = e = b - a;
    }
    if (std::fabs(fc) < std::fabs(fb)) {
      a = b;
      b = c;
      c = a;
      fa = fb;
      fb = fc;
      fc = fa;
    }
    double tol = 2.0 * 1e-16 * std::fabs(b) + 0.5 * x_tol;
    double m = 0.5 * (c - b);
    if (std::fabs(m) <= tol || fb == 0.0) return b;
    if (std::fabs(e) >= tol && std::fabs(fa) > std::fabs(fb)) {
      double s = fb / fa, p, q;
      if (a == c) {
        p = 2.0 * m * s;
        q = 1.0 - s;
      } else {
        double qq = fa / fc, r = fb / fc;
        p = s * (2.0 * m * qq * (qq - r) - (b - a) * (r - 1.0));
        q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
      }
      if (p > 0.0) q = -q;
      p = std::fabs(p);
      if (2.0 * p < std::min(3.0 * m * q - std::fabs(tol * q), std::fabs(e * q))) {
        e = d;
        d = p / q;
      } else {
        d = m;
        e = d;
      }
    } else {
      d = m;
      e = d;
    }
    a = b;
    fa = fb;
    b += std::fabs(d) > tol ? d : (m > 0.0 ? tol : -tol);
    fb = f(b);
  }
  return b;
}

std::vector<double> all_roots(const std::function<double(double)>& f, double a, double b,
                              int samples, const std::vector<double>& breakpoints, double x_tol) {
  // The samples are in order already: only the breakpoints are sorted, then merged in.
  std::vector<double> xs;
  xs.reserve(samples + 1 + breakpoints.size());
  for (int i = 0; i <= samples; ++i) xs.push_back(a + (b - a) * i / samples);
  const auto mid = static_cast<std::ptrdiff_t>(xs.size());
  for (double bp : breakpoints)
    if (bp > a && bp < b) xs.push_back(bp);
  std::sort(xs.begin() + mid, xs.end());
  std::inplace_merge(xs.begin(), xs.begin() + mid, xs.end());
  xs.erase(std::unique(xs.begin(), xs.end()), xs.end());

  std::vector<double> roots;
  double x0 = xs[0], f0 = f(x0);
  if (f0 == 0.0) roots.push_back(x0);
  for (size_t i = 1; i < xs.size(); ++i) {
    double x1 = xs[i], f1 = f(x1);
    if (!std::isfinite(f0) || !std::isfinite(f1)) {
      x0 = x1;
      f0 = f1;
      continue;
    }
    if (f1 == 0.0) {
      roots.push_back(x1);
    } else if (f0 * f1 < 0.0) {
      roots.push_back(brent_root(f, x0, x1, x_tol));
    }
    x0 = x1;
    f0 = f1;
  }
  return roots;
}

}  // namespace ibrsim
