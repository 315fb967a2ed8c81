#include "rms/serial_ops.h"

#include <cmath>
#include <cstring>

#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_dense.h>

namespace ibrsim {

namespace {

double* data(N_Vector v) {
  return NV_DATA_S(v);
}
sunindextype length(N_Vector v) {
  return NV_LENGTH_S(v);
}

// SUNRsqrt: the root of a sum of squares, 0 for a non-positive argument.
double root_or_zero(double x) {
  return x <= 0.0 ? 0.0 : std::sqrt(x);
}

// The elementwise kernels, each the expression SUNDIALS evaluates for its case.
void axpy(double a, N_Vector x, N_Vector y) {  // y ← a·x + y
  const double* xd = data(x);
  double* yd = data(y);
  const sunindextype n = length(x);
  if (a == 1.0) {
    for (sunindextype i = 0; i < n; ++i) yd[i] += xd[i];
  } else if (a == -1.0) {
    for (sunindextype i = 0; i < n; ++i) yd[i] -= xd[i];
  } else {
    for (sunindextype i = 0; i < n; ++i) yd[i] += a * xd[i];
  }
}

// z = f(x_i, y_i) for every entry.
template <class F>
void zip(N_Vector x, N_Vector y, N_Vector z, F f) {
  const double* xd = data(x);
  const double* yd = data(y);
  double* zd = data(z);
  const sunindextype n = length(x);
  for (sunindextype i = 0; i < n; ++i) zd[i] = f(xd[i], yd[i]);
}

template <class F>
void map(N_Vector x, N_Vector z, F f) {
  const double* xd = data(x);
  double* zd = data(z);
  const sunindextype n = length(x);
  for (sunindextype i = 0; i < n; ++i) zd[i] = f(xd[i]);
}

void linear_sum(double a, N_Vector x, double b, N_Vector y, N_Vector z) {
  if (b == 1.0 && z == y) return axpy(a, x, y);
  if (a == 1.0 && z == x) return axpy(b, y, x);
  if (a == 1.0 && b == 1.0) return zip(x, y, z, [](double u, double v) { return u + v; });
  if (a == 1.0 && b == -1.0) return zip(x, y, z, [](double u, double v) { return u - v; });
  if (a == -1.0 && b == 1.0) return zip(y, x, z, [](double u, double v) { return u - v; });
  // One coefficient 1: c·v1 + v2, the other vector the one scaled.
  if (a == 1.0) return zip(y, x, z, [b](double u, double v) { return b * u + v; });
  if (b == 1.0) return zip(x, y, z, [a](double u, double v) { return a * u + v; });
  if (a == -1.0) return zip(y, x, z, [b](double u, double v) { return b * u - v; });
  if (b == -1.0) return zip(x, y, z, [a](double u, double v) { return a * u - v; });
  if (a == b) return zip(x, y, z, [a](double u, double v) { return a * (u + v); });
  if (a == -b) return zip(x, y, z, [a](double u, double v) { return a * (u - v); });
  zip(x, y, z, [a, b](double u, double v) { return a * u + b * v; });
}

void set_const(double c, N_Vector z) {
  double* zd = data(z);
  const sunindextype n = length(z);
  for (sunindextype i = 0; i < n; ++i) zd[i] = c;
}

void scale(double c, N_Vector x, N_Vector z) {
  if (z == x) {
    double* xd = data(x);
    const sunindextype n = length(x);
    for (sunindextype i = 0; i < n; ++i) xd[i] *= c;
    return;
  }
  if (c == 1.0) {
    std::memcpy(data(z), data(x), static_cast<std::size_t>(length(x)) * sizeof(double));
  } else if (c == -1.0) {
    map(x, z, [](double u) { return -u; });
  } else {
    map(x, z, [c](double u) { return c * u; });
  }
}

void product(N_Vector x, N_Vector y, N_Vector z) {
  zip(x, y, z, [](double u, double v) { return u * v; });
}
void divide(N_Vector x, N_Vector y, N_Vector z) {
  zip(x, y, z, [](double u, double v) { return u / v; });
}
void absolute(N_Vector x, N_Vector z) {
  map(x, z, [](double u) { return std::fabs(u); });
}
void inverse(N_Vector x, N_Vector z) {
  map(x, z, [](double u) { return 1.0 / u; });
}
void add_const(N_Vector x, double b, N_Vector z) {
  map(x, z, [b](double u) { return u + b; });
}

// Σ (x_i·w_i)², in order; with a mask, over the entries whose id is positive.
double wsqr_sum(N_Vector x, N_Vector w) {
  const double* xd = data(x);
  const double* wd = data(w);
  const sunindextype n = length(x);
  double sum = 0.0;
  for (sunindextype i = 0; i < n; ++i) {
    const double p = xd[i] * wd[i];
    sum += p * p;
  }
  return sum;
}
double wsqr_sum_mask(N_Vector x, N_Vector w, N_Vector id) {
  const double* xd = data(x);
  const double* wd = data(w);
  const double* idd = data(id);
  const sunindextype n = length(x);
  double sum = 0.0;
  for (sunindextype i = 0; i < n; ++i)
    if (idd[i] > 0.0) {
      const double p = xd[i] * wd[i];
      sum += p * p;
    }
  return sum;
}
double wrms_norm(N_Vector x, N_Vector w) {
  return root_or_zero(wsqr_sum(x, w) / static_cast<double>(length(x)));
}
double wrms_norm_mask(N_Vector x, N_Vector w, N_Vector id) {
  return root_or_zero(wsqr_sum_mask(x, w, id) / static_cast<double>(length(x)));
}

// z = Σ c_i·X_i, accumulated from the first vector on.
int linear_combination(int nvec, double* c, N_Vector* X, N_Vector z) {
  if (nvec < 1) return -1;
  if (nvec == 1) {
    scale(c[0], X[0], z);
    return 0;
  }
  if (nvec == 2) {
    linear_sum(c[0], X[0], c[1], X[1], z);
    return 0;
  }
  double* zd = data(z);
  const sunindextype n = length(z);
  if (X[0] == z) {
    if (c[0] != 1.0)
      for (sunindextype j = 0; j < n; ++j) zd[j] *= c[0];
  } else {
    const double* xd = data(X[0]);
    for (sunindextype j = 0; j < n; ++j) zd[j] = c[0] * xd[j];
  }
  for (int i = 1; i < nvec; ++i) {
    const double* xd = data(X[i]);
    const double ci = c[i];
    for (sunindextype j = 0; j < n; ++j) zd[j] += ci * xd[j];
  }
  return 0;
}

// Z_i = a_i·x + Y_i.
int scale_add_multi(int nvec, double* a, N_Vector x, N_Vector* Y, N_Vector* Z) {
  if (nvec < 1) return -1;
  if (nvec == 1) {
    linear_sum(a[0], x, 1.0, Y[0], Z[0]);
    return 0;
  }
  const double* xd = data(x);
  const sunindextype n = length(x);
  for (int i = 0; i < nvec; ++i) {
    const double ai = a[i];
    const double* yd = data(Y[i]);
    double* zd = data(Z[i]);
    if (Y == Z) {
      for (sunindextype j = 0; j < n; ++j) zd[j] += ai * xd[j];
    } else {
      for (sunindextype j = 0; j < n; ++j) zd[j] = ai * xd[j] + yd[j];
    }
  }
  return 0;
}

// Pair by pair. SUNDIALS decides its cases once for the arrays (and tests the arrays, not the
// pairs, for an output that is an input), but every case it may then take for a pair computes
// that pair's linear_sum expression: the aliased branches differ only by the order of an
// addition's operands.
int linear_sum_vector_array(int nvec, double a, N_Vector* X, double b, N_Vector* Y, N_Vector* Z) {
  if (nvec < 1) return -1;
  for (int i = 0; i < nvec; ++i) linear_sum(a, X[i], b, Y[i], Z[i]);
  return 0;
}

int scale_vector_array(int nvec, double* c, N_Vector* X, N_Vector* Z) {
  if (nvec < 1) return -1;
  if (nvec == 1) {
    scale(c[0], X[0], Z[0]);
    return 0;
  }
  for (int i = 0; i < nvec; ++i) {
    const double ci = c[i];
    if (X == Z) {
      double* xd = data(X[i]);
      const sunindextype n = length(X[i]);
      for (sunindextype j = 0; j < n; ++j) xd[j] *= ci;
    } else {
      map(X[i], Z[i], [ci](double u) { return ci * u; });
    }
  }
  return 0;
}

int const_vector_array(int nvec, double c, N_Vector* Z) {
  if (nvec < 1) return -1;
  for (int i = 0; i < nvec; ++i) set_const(c, Z[i]);
  return 0;
}

int wrms_norm_vector_array(int nvec, N_Vector* X, N_Vector* W, double* nrm) {
  if (nvec < 1) return -1;
  for (int i = 0; i < nvec; ++i) nrm[i] = wrms_norm(X[i], W[i]);
  return 0;
}

int wrms_norm_mask_vector_array(int nvec, N_Vector* X, N_Vector* W, N_Vector id, double* nrm) {
  if (nvec < 1) return -1;
  for (int i = 0; i < nvec; ++i) nrm[i] = wrms_norm_mask(X[i], W[i], id);
  return 0;
}

int dense_zero(SUNMatrix a) {
  std::memset(SM_DATA_D(a), 0, static_cast<std::size_t>(SM_LDATA_D(a)) * sizeof(double));
  return SUNMAT_SUCCESS;
}

}  // namespace

void use_compiled_serial_ops(N_Vector v) {
  N_Vector_Ops o = v->ops;
  o->nvlinearsum = linear_sum;
  o->nvconst = set_const;
  o->nvprod = product;
  o->nvdiv = divide;
  o->nvscale = scale;
  o->nvabs = absolute;
  o->nvinv = inverse;
  o->nvaddconst = add_const;
  o->nvwrmsnorm = wrms_norm;
  o->nvwrmsnormmask = wrms_norm_mask;
  o->nvwsqrsumlocal = wsqr_sum;
  o->nvwsqrsummasklocal = wsqr_sum_mask;
  if (o->nvlinearcombination) o->nvlinearcombination = linear_combination;
  if (o->nvscaleaddmulti) o->nvscaleaddmulti = scale_add_multi;
  if (o->nvlinearsumvectorarray) o->nvlinearsumvectorarray = linear_sum_vector_array;
  if (o->nvscalevectorarray) o->nvscalevectorarray = scale_vector_array;
  if (o->nvconstvectorarray) o->nvconstvectorarray = const_vector_array;
  if (o->nvwrmsnormvectorarray) o->nvwrmsnormvectorarray = wrms_norm_vector_array;
  if (o->nvwrmsnormmaskvectorarray) o->nvwrmsnormmaskvectorarray = wrms_norm_mask_vector_array;
}

void use_compiled_dense_ops(SUNMatrix a) {
  a->ops->zero = dense_zero;
}

}  // namespace ibrsim
