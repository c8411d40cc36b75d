"""Newton corrector on the bordered system H(u) = 0, row . u = c.

With row = tangent and c = tangent . u0 + ds this is the pseudo-arclength corrector; with
row = e_lam it fixes the parameter (start point, points exactly on a bound).
The iteration is a chord method: it keeps a factorised matrix (the one from the previous
point, when the caller has it) as long as the residual contracts, and re-evaluates the
Jacobian at the current iterate (a full Newton update) when it does not.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
import scipy.linalg as sla

from .system import ExtendedSystem

Array = np.ndarray

# A chord step must cut the residual at least by this factor; otherwise the Jacobian is
# refreshed. 0.25 keeps the chord only where it converges about as fast as 2 Newton steps.
CONTRACTION = 0.25
# An iteration whose residual grows this much over the start is diverging: stop early.
DIVERGENCE = 1e4
# A converging chord or Newton iteration shrinks its steps at least by CONTRACTION; steps
# that shrink by less than this factor have hit the noise floor of f.
STAGNATION = 0.5


# A Broyden update whose denominator is below this would blow the step up: the updates
# start again from the chord matrix instead.
BROYDEN_BREAKDOWN = 0.1


class StepFailure(RuntimeError):
    """The corrector did not converge (or could not run): the step fails and is retried
    shorter, or the point it was to find is not found."""


@dataclass
class NewtonResult:
    u: Array
    converged: bool
    iterations: int
    jacobian_updates: int
    message: str = ""


class Broyden:
    """Broyden's (good) method on a factorised chord matrix (`solve(b)` = H0^-1 b), as Kelley's
    brsol: each step is the chord step for the new residual corrected by the rank-one updates
    of the earlier steps, which are all it keeps (inner products weighted by `weight`). Where
    the chord contracts slowly the updates learn the few directions in which the matrix is
    off, and the iteration turns superlinear."""

    def __init__(self, solve: Callable[[Array], Array], weight: Array) -> None:
        self.solve, self.weight = solve, weight
        self.steps: list[Array] = []
        self.norms: list[float] = []

    def step(self, r: Array) -> Array:
        """The step from the iterate with residual r, the last step returned having been taken."""
        chord = -self.solve(r)
        z = chord.copy()
        s, norms = self.steps, self.norms
        for j in range(len(s) - 1):
            z += s[j + 1] * (float(self.weight @ (s[j] * z)) / norms[j])
        if s:
            denominator = 1.0 - float(self.weight @ (s[-1] * z)) / norms[-1]
            if abs(denominator) < BROYDEN_BREAKDOWN:  # start again from the chord step
                s.clear()
                norms.clear()
                z = chord
            else:
                z = z / denominator
        s.append(z)
        norms.append(float(self.weight @ (z * z)))
        return z


def bordered_matrix(H_u: Array, row: Array) -> Array:
    return np.vstack([H_u, row[None, :]])


def factor(M: Array) -> tuple:
    """LU factors of M. An exactly singular M is not an error here: solves then give
    non-finite values, which the callers check and report."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sla.LinAlgWarning)
        return sla.lu_factor(M)


def solve_bordered(
    ext: ExtendedSystem,
    u: Array,
    row: Array,
    c: float,
    tol: float,
    residual_tol: float,
    max_iter: int,
    lu: Optional[tuple] = None,
    broyden: Optional[Array] = None,
) -> NewtonResult:
    """Solve H(u) = 0, row . u = c from the guess u; `lu` is an optional factorised
    bordered matrix to start the chord with. With `broyden` (the weights of the unknowns in
    its inner products) the chord steps are corrected by Broyden's updates, and the matrix
    is refreshed only where the residual grows. Model failures propagate as EvaluationError."""
    u = np.array(u, dtype=float)
    updates = 0
    fresh = False  # is `lu` the Jacobian at the current iterate?
    if lu is None:
        lu = factor(bordered_matrix(ext.H_u(u), row))
        updates, fresh = 1, True

    def updated(lu: tuple) -> Optional[Broyden]:
        return None if broyden is None else Broyden(lambda b: sla.lu_solve(lu, b), broyden)

    steps = updated(lu)
    r = np.append(ext.H(u), row @ u - c)
    r0 = np.linalg.norm(r, np.inf)
    rnorm, dprev = r0, np.inf
    for it in range(1, max_iter + 1):
        du = sla.lu_solve(lu, -r) if steps is None else steps.step(r)
        if not np.all(np.isfinite(du)):
            return NewtonResult(u, False, it, updates, "singular corrector matrix")
        u = u + du
        r = np.append(ext.H(u), row @ u - c)
        rnew = np.linalg.norm(r, np.inf)
        dnorm = np.linalg.norm(du, np.inf)
        # componentwise: a parameter in the thousands must not loosen the test on states
        # near zero (relative for large components, absolute below 1)
        step_ok = bool(np.all(np.abs(du) <= tol * (1.0 + np.abs(u))))
        # Steps that stop shrinking while the residual is within tolerance are driven by
        # the rounding noise of f (an FMU's inner solver): no iteration can do better.
        at_noise_floor = rnorm <= residual_tol and dnorm > STAGNATION * dprev
        if rnew <= residual_tol and (step_ok or at_noise_floor):
            return NewtonResult(u, True, it, updates)
        if rnew > DIVERGENCE * max(r0, residual_tol):
            return NewtonResult(u, False, it, updates, f"corrector diverged (|f| = {rnew:.3g})")
        slow = rnew > rnorm if steps is not None else (rnew > CONTRACTION * rnorm or fresh)
        if rnew > residual_tol and slow:
            # chord too slow (or we already are in full Newton): Jacobian at the new iterate
            lu = factor(bordered_matrix(ext.H_u(u), row))
            steps = updated(lu)
            updates += 1
            fresh = True
        rnorm, dprev = rnew, dnorm
    return NewtonResult(u, False, max_iter, updates,
                        f"corrector not converged in {max_iter} iterations (|f| = {rnorm:.3g})")

