// What the engine's own SUNDIALS direct linear solvers share (rms/dense_lu.h, rms/klu_solver.h):
// the type, the identity, the last flag and the freeing of a Content that has a `last_flag`
// member and is owned by the solver. Each solver supplies its setup and solve.
#pragma once

#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>

namespace ibrsim {

template <class Content>
Content* solver_content(SUNLinearSolver s) {
  return static_cast<Content*>(s->content);
}

// A solver owning `c` (deleted with it), or nullptr (and `c` deleted) when SUNDIALS has no memory.
template <class Content>
SUNLinearSolver make_direct_solver(SUNContext ctx, Content* c,
                                   int (*setup)(SUNLinearSolver, SUNMatrix),
                                   int (*solve)(SUNLinearSolver, SUNMatrix, N_Vector, N_Vector,
                                                sunrealtype)) {
  SUNLinearSolver s = SUNLinSolNewEmpty(ctx);
  if (s == nullptr) {
    delete c;
    return nullptr;
  }
  s->ops->gettype = [](SUNLinearSolver) { return SUNLINEARSOLVER_DIRECT; };
  s->ops->getid = [](SUNLinearSolver) { return SUNLINEARSOLVER_CUSTOM; };
  s->ops->initialize = [](SUNLinearSolver ls) {
    solver_content<Content>(ls)->last_flag = SUNLS_SUCCESS;
    return static_cast<int>(SUNLS_SUCCESS);
  };
  s->ops->setup = setup;
  s->ops->solve = solve;
  s->ops->lastflag = [](SUNLinearSolver ls) -> sunindextype {
    return solver_content<Content>(ls)->last_flag;
  };
  s->ops->free = [](SUNLinearSolver ls) {
    if (ls == nullptr) return static_cast<int>(SUNLS_SUCCESS);
    delete solver_content<Content>(ls);
    ls->content = nullptr;
    SUNLinSolFreeEmpty(ls);
    return static_cast<int>(SUNLS_SUCCESS);
  };
  s->content = c;
  return s;
}

}  // namespace ibrsim
