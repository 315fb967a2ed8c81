#include "rms/klu_solver.h"

#include <algorithm>
#include <vector>

#include <klu.h>
#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include "rms/direct_solver.h"

namespace ibrsim {

namespace {

static_assert(sizeof(sunindextype) == sizeof(SuiteSparse_long),
              "SUNDIALS' index type and KLU's long interface must agree");

// Below this reciprocal condition estimate a refactorisation's pivots are not trusted.
constexpr double kMinRcond = 1e-13;

// Its numeric factors freed with it.
struct Content {
  Content() = default;
  Content(const Content&) = delete;
  Content& operator=(const Content&) = delete;
  ~Content() {
    if (numeric) klu_l_free_numeric(&numeric, &common);
    if (symbolic) klu_l_free_symbolic(&symbolic, &common);
  }
  klu_l_common common;
  klu_l_symbolic* symbolic = nullptr;
  klu_l_numeric* numeric = nullptr;
  bool refresh = true;
  long factorizations = 0, refactorizations = 0;
  sunindextype last_flag = 0;
};

Content* content(SUNLinearSolver s) {
  return solver_content<Content>(s);
}

SuiteSparse_long* idx(sunindextype* p) {
  return reinterpret_cast<SuiteSparse_long*>(p);
}

// A positive flag is recoverable: IDA retries with a smaller step.
int setup(SUNLinearSolver s, SUNMatrix a) {
  Content& c = *content(s);
  const auto n = static_cast<SuiteSparse_long>(SUNSparseMatrix_Columns(a));
  SuiteSparse_long* ap = idx(SUNSparseMatrix_IndexPointers(a));
  SuiteSparse_long* ai = idx(SUNSparseMatrix_IndexValues(a));
  double* ax = SUNSparseMatrix_Data(a);
  if (!c.symbolic) {
    c.symbolic = klu_l_analyze(n, ap, ai, &c.common);
    if (!c.symbolic) {
      c.last_flag = 1;
      return SUNLS_PACKAGE_FAIL_UNREC;
    }
  }
  if (c.numeric && !c.refresh) {
    if (klu_l_refactor(ap, ai, ax, c.symbolic, c.numeric, &c.common) &&
        klu_l_rcond(c.symbolic, c.numeric, &c.common) && c.common.rcond >= kMinRcond) {
      ++c.refactorizations;
      c.last_flag = SUNLS_SUCCESS;
      return SUNLS_SUCCESS;
    }
  }
  if (c.numeric) klu_l_free_numeric(&c.numeric, &c.common);
  c.numeric = klu_l_factor(ap, ai, ax, c.symbolic, &c.common);
  ++c.factorizations;
  if (!c.numeric) {
    c.last_flag = 1;
    c.refresh = true;
    return SUNLS_LUFACT_FAIL;
  }
  c.refresh = false;
  c.last_flag = SUNLS_SUCCESS;
  return SUNLS_SUCCESS;
}

int solve(SUNLinearSolver s, SUNMatrix a, N_Vector x, N_Vector b, sunrealtype) {
  Content& c = *content(s);
  const auto n = static_cast<SuiteSparse_long>(SUNSparseMatrix_Columns(a));
  double* xv = N_VGetArrayPointer(x);
  const double* bv = N_VGetArrayPointer(b);
  if (xv != bv) std::copy(bv, bv + n, xv);
  if (!klu_l_solve(c.symbolic, c.numeric, n, 1, xv, &c.common)) {
    c.last_flag = 1;
    return SUNLS_PACKAGE_FAIL_REC;
  }
  c.last_flag = SUNLS_SUCCESS;
  return SUNLS_SUCCESS;
}

}  // namespace

SUNLinearSolver make_klu_solver(SUNContext ctx) {
  auto* c = new Content;
  klu_l_defaults(&c->common);
  return make_direct_solver(ctx, c, setup, solve);
}

void klu_solver_refresh(SUNLinearSolver s) {
  content(s)->refresh = true;
}
long klu_solver_factorizations(SUNLinearSolver s) {
  return content(s)->factorizations;
}
long klu_solver_refactorizations(SUNLinearSolver s) {
  return content(s)->refactorizations;
}

}  // namespace ibrsim
