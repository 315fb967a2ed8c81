// Unit tests of the RMS engine's building blocks.
#include <gtest/gtest.h>

#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <Eigen/Dense>

#include "rms/dense_lu.h"

namespace ibrsim {
namespace {

struct Sundials {
  SUNContext ctx = nullptr;
  Sundials() { SUNContext_Create(nullptr, &ctx); }
  ~Sundials() { SUNContext_Free(&ctx); }
};

TEST(DenseLu, SolvesANonsymmetricSystemThatNeedsPivoting) {
  Sundials s;
  const int n = 3;
  // a(0,0) = 0 forces a row exchange. Solution of A x = b by hand: x = (1, 2, 3).
  const double a[3][3] = {{0.0, 2.0, 1.0}, {1.0, 1.0, 1.0}, {4.0, -1.0, 2.0}};
  const double x_true[3] = {1.0, 2.0, 3.0};
  SUNMatrix m = SUNDenseMatrix(n, n, s.ctx);
  N_Vector b = N_VNew_Serial(n, s.ctx), x = N_VNew_Serial(n, s.ctx);
  for (int i = 0; i < n; ++i) {
    double bi = 0.0;
    for (int j = 0; j < n; ++j) {
      SM_ELEMENT_D(m, i, j) = a[i][j];
      bi += a[i][j] * x_true[j];
    }
    NV_Ith_S(b, i) = bi;  // (7, 6, 8)
  }
  SUNLinearSolver ls = make_dense_lu_solver(n, s.ctx);
  ASSERT_EQ(SUNLinSolGetType(ls), SUNLINEARSOLVER_DIRECT);
  ASSERT_EQ(SUNLinSolInitialize(ls), SUNLS_SUCCESS);
  ASSERT_EQ(SUNLinSolSetup(ls, m), SUNLS_SUCCESS);
  ASSERT_EQ(SUNLinSolSolve(ls, m, x, b, 0.0), SUNLS_SUCCESS);
  for (int i = 0; i < n; ++i) EXPECT_NEAR(NV_Ith_S(x, i), x_true[i], 1e-14);
  SUNLinSolFree(ls);
  N_VDestroy(x);
  N_VDestroy(b);
  SUNMatDestroy(m);
}

TEST(DenseLu, ReportsASingularMatrixAsARecoverableFailure) {
  Sundials s;
  const int n = 2;
  SUNMatrix m = SUNDenseMatrix(n, n, s.ctx);
  SM_ELEMENT_D(m, 0, 0) = 1.0;
  SM_ELEMENT_D(m, 0, 1) = 2.0;
  SM_ELEMENT_D(m, 1, 0) = 2.0;
  SM_ELEMENT_D(m, 1, 1) = 4.0;  // rank 1
  SUNLinearSolver ls = make_dense_lu_solver(n, s.ctx);
  // A positive flag: IDA retries with a smaller step instead of giving up.
  EXPECT_GT(SUNLinSolSetup(ls, m), 0);
  EXPECT_EQ(SUNLinSolLastFlag(ls), 2);
  SUNLinSolFree(ls);
  SUNMatDestroy(m);
}

}  // namespace
}  // namespace ibrsim
