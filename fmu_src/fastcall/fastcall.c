/* Loops of FMI 2.0 calls into an FMU that fmpy has loaded, for harness/fastcall.py.

   From Python each FMI call costs tens of microseconds (ctypes, fmpy's checks, the harness's
   bookkeeping), against well under one inside a small model; here one call from Python makes
   all the FMI calls of a finite-difference Jacobian, or of one with directional derivatives.
   Python passes the FMU's own function pointers and its component. There are no numerics here:
   Python builds the states and takes the differences, the same code with or without this
   library. A loop stops at the first call that returns worse than fmi2Warning (fmpy's rule
   too), or at derivatives that are not finite, and says where, so that harness reports it as
   it would report a single call. */
#include <math.h>
#include <stddef.h>

#include "fmi2FunctionTypes.h"

/* Why a loop stopped: a call that failed (the FMI functions in the order of harness/fastcall.py),
   or derivatives that are not all finite although fmi2GetDerivatives returned fmi2OK. */
enum { FC_SET_CONTINUOUS_STATES, FC_GET_DERIVATIVES, FC_GET_DIRECTIONAL_DERIVATIVE, FC_NOT_FINITE };

/* Where a loop stopped: why, the failed call's status, and the index of its point or seed (so
   also the number of points or seeds done before it). */
typedef struct {
  int status;
  int reason;
  size_t index;
} fc_stop;

static int stop_at(fc_stop* stop, fmi2Status status, int reason, size_t index) {
  stop->status = status;
  stop->reason = reason;
  stop->index = index;
  return 1;
}

/* 1, with `stop` filled in, if a call returned worse than fmi2Warning. */
static int failed(fmi2Status status, int reason, size_t index, fc_stop* stop) {
  return status > fmi2Warning && stop_at(stop, status, reason, index);
}

static int all_finite(const fmi2Real* values, const size_t* rows, size_t nrows) {
  for (size_t r = 0; r < nrows; ++r)
    if (!isfinite(values[rows[r]])) return 0;
  return 1;
}

/* dx[k] = f(x[k]) for the m state vectors x[k] (rows of nx values): fmi2SetContinuousStates
   then fmi2GetDerivatives for each, and the derivatives of `rows` checked to be finite (a
   derivative that nobody reads may be anything). Returns 0, or 1 with `stop` filled in. */
int fc_derivatives(fmi2SetContinuousStatesTYPE* set_states, fmi2GetDerivativesTYPE* get_derivatives,
                   fmi2Component c, size_t nx, size_t m, const fmi2Real* x, fmi2Real* dx,
                   const size_t* rows, size_t nrows, fc_stop* stop) {
  for (size_t k = 0; k < m; ++k) {
    if (failed(set_states(c, x + k * nx, nx), FC_SET_CONTINUOUS_STATES, k, stop) ||
        failed(get_derivatives(c, dx + k * nx, nx), FC_GET_DERIVATIVES, k, stop))
      return 1;
    if (!all_finite(dx + k * nx, rows, nrows)) return stop_at(stop, fmi2OK, FC_NOT_FINITE, k);
  }
  return 0;
}

/* out[k] = d unknowns / d knowns[k] (a row of nu values for each of the nk knowns: the columns
   of a Jacobian), one fmi2GetDirectionalDerivative call with seed 1 each. Returns 0, or 1 with
   `stop` filled in. */
int fc_directional(fmi2GetDirectionalDerivativeTYPE* directional, fmi2Component c,
                   const fmi2ValueReference* unknowns, size_t nu, const fmi2ValueReference* knowns,
                   size_t nk, fmi2Real* out, fc_stop* stop) {
  const fmi2Real seed = 1.0;
  for (size_t k = 0; k < nk; ++k) {
    if (failed(directional(c, unknowns, nu, knowns + k, 1, &seed, out + k * nu),
               FC_GET_DIRECTIONAL_DERIVATIVE, k, stop))
      return 1;
  }
  return 0;
}

/* The Jacobians at m state vectors x[k] (rows of nx values): for each, fmi2SetContinuousStates,
   then the nk directional derivatives of fc_directional into out[k] (nk rows of nu, the
   columns of that point's Jacobian). Returns 0, or 1 with `stop` filled in: its index is
   k * (nk + 1) for the states of point k, k * (nk + 1) + 1 + j for its seed j. */
int fc_jacobians(fmi2SetContinuousStatesTYPE* set_states,
                 fmi2GetDirectionalDerivativeTYPE* directional, fmi2Component c, size_t nx,
                 size_t m, const fmi2Real* x, const fmi2ValueReference* unknowns, size_t nu,
                 const fmi2ValueReference* knowns, size_t nk, fmi2Real* out, fc_stop* stop) {
  for (size_t k = 0; k < m; ++k) {
    if (failed(set_states(c, x + k * nx, nx), FC_SET_CONTINUOUS_STATES, k * (nk + 1), stop))
      return 1;
    if (fc_directional(directional, c, unknowns, nu, knowns, nk, out + k * nk * nu, stop)) {
      stop->index += k * (nk + 1) + 1;
      return 1;
    }
  }
  return 0;
}
