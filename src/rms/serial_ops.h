// Compiled replacements for the serial N_Vector and dense SUNMatrix operations IDA calls.
//
// Debian 12's SUNDIALS 6.4.1 libraries are built without optimisation (every loop at -O0:
// each variable stored to and reloaded from the stack), so on the RMS engine's short vectors
// (a dozen entries per converter) the vector operations were about half of a Case 1 process's
// instructions (docs/PERFORMANCE.md). These do the same arithmetic, entry by entry in the same
// order and with the same special cases (a coefficient of ±1, equal or opposite coefficients,
// an output that is an input), so that every result is bit for bit SUNDIALS's own: the unit
// tests compare each one with the library's on random data. The file is compiled without
// floating-point contraction (no fused multiply-add), as SUNDIALS's are.
#pragma once

#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nvector.h>

namespace ibrsim {

// Replaces the operations of a serial vector (N_VNew_Serial) by these. Clones copy their
// original's operations, so IDA's own vectors, cloned from the ones it is given, use them too.
// A fused or vector-array operation is replaced only where it is enabled.
void use_compiled_serial_ops(N_Vector v);

// Replaces a dense matrix's (SUNDenseMatrix) zero, copy and scale-add operations.
void use_compiled_dense_ops(SUNMatrix a);

}  // namespace ibrsim
