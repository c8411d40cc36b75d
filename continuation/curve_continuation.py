"""What the continuations of Hopf curves and fold curves share.

Both follow a curve of solutions of a defining system G(u) = 0, with u = (x, ..., a1, a2)
ending in the two free parameters and one unknown more than equations, by the
pseudo-arclength predictor, chord corrector and step control of equilibria (arclength.py).
`CurveSystem` holds the derivative pieces of such defining systems: f_x v by directional
differences and the second derivatives d(f_x v)/dx, d(f_x v)/da by differences of
differences (of f_x along v, and where the system has jac_p of f_a along v at the same
points: an FMU's Jacobian is most of a curve's cost, and its f_p input columns come with
it). `CurveContinuation` is the loop: start, steps, bounds, codimension-2 points located by
Brent's method along a segment and inserted in order, diagnostics. Subclasses supply the
defining system, the start, the data of a point, its test functions and the result's points.

The arclength is measured in a weighted norm |du|_W = |du * weights|: the parameters in
units of CurveOptions.scales (and a Hopf curve's omega in units of omega_scale), the rest
as they are. The tangent has |t|_W = 1 and the corrector's extra row is the W-inner
product with it, so steps, angles and the predictor all follow the weighted geometry;
with no scales the weights are 1 and the norm is Euclidean.

`turning_test` is the test of a turning point of the curve in its second parameter (TP):
the a2 component of the tangent, which changes sign where a2 is extreme along the curve
(the nose of a stability boundary). The curve is regular there (only its projection on a2
turns), so the pseudo-arclength steps pass it and Brent's method locates the sign change.
(Fold curves do not use it: at a cusp a2 is extreme too, and CP says more.)
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from . import events as ev
from .curve import TURNING_POINT
from .newton import StepFailure, bordered_matrix, factor, solve_bordered
from .options import CurveOptions
from .step_control import StepControl
from .system import FD_STEP, EvaluationError, ExtendedSystem, System, parameter_index

Array = np.ndarray
# Step of the differences of differences in the corrector matrix: the inner differences
# carry errors ~1e-10, so the outer error is ~1e-10/h + h^2, smallest near eps^(1/4).
# ~1e-6 is enough for the chord iteration, whose solution is set by the residuals alone.
SECOND_STEP = np.finfo(float).eps ** 0.25
# Step of f_x v in the residuals, which alone set where the curve lies: extrapolated
# central differences err by ~h^4 |f^(5)| (truncation) + eps |f| / h (rounding), which
# balance near eps^(1/5) ~ 7e-4 at ~1e-13 (plain ones at eps^(1/3) err by ~1e-11, which
# is all of the distance to a cusp at 1e-11 from it). The larger step also divides the
# noise of an FMU's inner solver by a larger h.
JV_STEP = np.finfo(float).eps ** 0.2
FAILURES = (EvaluationError, StepFailure, np.linalg.LinAlgError)
# A test function of a codimension-2 point: its value at the point pt at arclength s.
Test = Callable[[float, Any], Optional[float]]


def unknown_weights(size: int, scales: Optional[tuple[float, float]]) -> Array:
    """Weights of the arclength norm of u = (..., a1, a2): 1, and 1 / scales for a1, a2."""
    weights = np.ones(size)
    if scales is not None:
        weights[-2:] = 1.0 / np.asarray(scales, dtype=float)
    return weights


class CurveSystem:
    """Derivative pieces of a defining system in the parameters (a1, a2) = p[i1], p[i2]."""

    def __init__(self, ext: ExtendedSystem, i1: int, i2: int) -> None:
        self.ext, self.i1, self.i2, self.n = ext, i1, i2, ext.n

    def params(self, a: Array) -> Array:
        p = self.ext.p0.copy()
        p[self.i1], p[self.i2] = a
        return p

    def jv(self, x: Array, p: Array, v: Array) -> Array:
        """f_x v: the system's jac_x, or central differences along v with steps h and 2h,
        Richardson-extrapolated (see JV_STEP)."""
        if self.ext.has_jac_x:
            return self.ext.jac_x_at(x, p) @ v
        nv = np.linalg.norm(v)
        if nv == 0.0:
            return np.zeros(self.n)
        h = JV_STEP * max(1.0, np.linalg.norm(x, np.inf))
        e = v / nv

        def d(h: float) -> Array:
            return (self.ext.f_at(x + h * e, p) - self.ext.f_at(x - h * e, p)) / (2 * h)
        return nv * (4.0 * d(h) - d(2.0 * h)) / 3.0

    def d_jv_dx(self, x: Array, p: Array, v: Array) -> Array:
        """d(f_x v)/dx = f_xx[v, .] = the derivative of f_x along v (symmetry of f_xx)."""
        nv = np.linalg.norm(v)
        if nv == 0.0:
            return np.zeros((self.n, self.n))
        h = SECOND_STEP * max(1.0, np.linalg.norm(x, np.inf))
        e = v / nv
        return nv * (self.ext.jac_x_at(x + h * e, p) - self.ext.jac_x_at(x - h * e, p)) / (2 * h)

    @property
    def exact_parameter_columns(self) -> bool:
        """Does the system give f_x and f_p of its own (an FMU: from one set of directional
        derivatives per point, f_p's input columns at no extra cost after f_x)?"""
        return self.ext.has_jac_x and self.ext.has_jac_p

    def jv_derivatives(self, x: Array, p: Array, vs: tuple[Array, ...]
                       ) -> tuple[Array, list[tuple[Array, Array]]]:
        """f_a (n x 2) and, for each v of vs, d(f_x v)/dx (n x n) and d(f_x v)/da (n x 2).
        Where the system has jac_p both derivatives of f_x v come from f_x and f_a at the same
        two points x +- h v/|v| (f_xa v is the derivative of f_a along v, as f_xx[v, .] is
        f_x's): per v 2 Jacobians instead of the 4 that differences of f_x v in a1 and a2 add
        to them (`param_columns`)."""
        if not self.exact_parameter_columns:
            f_a, jv_a = self.param_columns(x, p, vs)
            return f_a, [(self.d_jv_dx(x, p, v), v_a) for v, v_a in zip(vs, jv_a)]
        return self.param_columns(x, p, ())[0], [self._along(x, p, v) for v in vs]

    def _along(self, x: Array, p: Array, v: Array) -> tuple[Array, Array]:
        """d(f_x v)/dx and d(f_x v)/da by central differences of f_x and f_a along v."""
        nv = np.linalg.norm(v)
        if nv == 0.0:
            return np.zeros((self.n, self.n)), np.zeros((self.n, 2))
        h = SECOND_STEP * max(1.0, np.linalg.norm(x, np.inf))
        e = v / nv
        (J_up, a_up), (J_dn, a_dn) = (self._linearised(x + s * h * e, p) for s in (1.0, -1.0))
        return nv * (J_up - J_dn) / (2 * h), nv * (a_up - a_dn) / (2 * h)

    def _linearised(self, x: Array, p: Array) -> tuple[Array, Array]:
        """f_x and f_a at (x, p), f_a right after f_x (an FMU caches its Jacobian by the point)."""
        J = self.ext.jac_x_at(x, p)
        return J, self.ext.jac_p_at(x, p)[:, [self.i1, self.i2]]

    def param_columns(self, x: Array, p: Array, vs: tuple[Array, ...]
                      ) -> tuple[Array, list[Array]]:
        """f_a (n x 2) and, for each v of vs, d(f_x v)/da (n x 2)."""
        f_a = np.empty((self.n, 2))
        jv_a = [np.empty((self.n, 2)) for _ in vs]
        for k, index in enumerate((self.i1, self.i2)):
            h = FD_STEP * max(1.0, abs(p[index]))
            hs = SECOND_STEP * max(1.0, abs(p[index]))
            up, dn = p.copy(), p.copy()
            up[index] += h
            dn[index] -= h
            f_a[:, k] = (self.ext.f_at(x, up) - self.ext.f_at(x, dn)) / (up[index] - dn[index])
            if not vs:
                continue
            up[index], dn[index] = p[index] + hs, p[index] - hs
            # every v at up, then every v at dn: one f_x at each (ExtendedSystem keeps the last)
            above = [self.jv(x, up, v) for v in vs]
            below = [self.jv(x, dn, v) for v in vs]
            for column, a, b in zip(jv_a, above, below):
                column[:, k] = (a - b) / (up[index] - dn[index])
        return f_a, jv_a


@dataclass
class CurveState:
    """A converged point of the defining system with what the next step needs; subclasses
    add the data of their test functions."""

    u: Array
    H_u: Array
    t: Array          # tangent along the direction of continuation, |t|_W = 1
    lu: tuple         # LU factors of [[H_u], [row(t)^T]]: the chord matrix of the next step


class CurveContinuation:
    """The continuation loop; see the module docstring for what subclasses supply:
    `dsys` (H, H_u), `curve` (a Curve), `weights` (of the arclength norm, from
    unknown_weights), `_start`, `_state`, `_tests`, `_append`, and optionally `_accept`,
    `_end`, `_failure_hint`."""

    # the message of a curve whose end point (_end) was detected but not located
    end_failure = "the end point of the curve was not located"

    def __init__(self, system: System, x0: Array, p0: Array, options: CurveOptions,
                 progress: Optional[Callable[[int, float, float], None]]) -> None:
        self.opts = options
        self.i1, self.i2 = (parameter_index(system, q) for q in options.parameters)
        if self.i1 == self.i2:
            raise ValueError(f"{options.parameters} name the same parameter twice")
        p0 = np.array(p0, dtype=float).reshape(-1)
        x0 = np.array(x0, dtype=float).reshape(-1)
        names = list(system.parameter_names)
        if p0.size != len(names) or x0.size != system.n:
            raise ValueError(f"x0 has {x0.size} of {system.n} states, "
                             f"p0 {p0.size} of {len(names)} parameters")
        self.system, self.x0, self.p0, self.n = system, x0, p0, system.n
        self.ext = ExtendedSystem(system, p0, self.i1)
        self.names = (names[self.i1], names[self.i2])
        self.fixed = {k: float(v) for i, (k, v) in enumerate(zip(names, p0))
                      if i not in (self.i1, self.i2)}
        self.progress = progress
        self.newton_iterations = 0
        self.steps = StepControl(options.steps)
        self.warnings: list[str] = []
        self.dsys: Any = None
        self.curve: Any = None
        self.weights: Array = np.ones(0)

    # --- what subclasses supply ---------------------------------------------------------
    def _start(self) -> CurveState:
        raise NotImplementedError

    def _state(self, u: Array, H_u: Array, t: Array, lu: tuple) -> CurveState:
        """The point with the data of its test functions."""
        raise NotImplementedError

    def _tests(self, a: CurveState, b: CurveState, s_end: float) -> list[tuple[str, Test]]:
        """(label, test function) of each codimension-2 point detected between a and b."""
        raise NotImplementedError

    def _append(self, pt: CurveState, label: Optional[str]) -> None:
        raise NotImplementedError

    def _accept(self, pt: CurveState) -> CurveState:
        """An accepted point, made ready to be the start of the next step."""
        return pt

    def _end(self, a: CurveState, b: CurveState, s_end: float
             ) -> Optional[tuple[CurveState, str, str]]:
        """(point, label, message) if the curve ends between a and b."""
        return None

    def _failure_hint(self) -> str:
        return ""

    # --- the loop -----------------------------------------------------------------------
    def run(self) -> Any:
        clock = time.perf_counter()
        try:
            cur = self._start()
        except FAILURES as exc:
            return self._finish(clock, False, f"no start point: {exc}")
        self._append(cur, "EP")
        steps, n_regular, budget = self.steps, 1, self.opts.steps.max_points
        while True:
            if n_regular >= budget:
                self.curve.points[-1].label = "UZ"
                return self._finish(clock, True, f"point budget of {budget} reached")
            try:
                ds = steps.ds
                row = self._row(cur.t)
                u, iterations, refreshed = self._newton(cur.u + ds * cur.t, row,
                                                        float(row @ cur.u) + ds, cur.lu)
                new = self._point(u, cur.t)
            except FAILURES as exc:
                if not steps.retry_after_failure():
                    self.curve.points[-1].label = "MX"
                    return self._finish(clock, False,
                                        f"corrector failed at the minimum step {steps.ds:.3g}: {exc}"
                                        + self._failure_hint())
                continue
            angle = float(np.arccos(np.clip(self._row(cur.t) @ new.t, -1.0, 1.0)))
            if steps.too_sharp(angle):
                continue
            try:
                end = self._end(cur, new, steps.ds)
            except (*FAILURES, ValueError, RuntimeError) as exc:
                self.curve.points[-1].label = "MX"
                return self._finish(clock, False, f"{self.end_failure}: {exc}")
            if end is not None:
                pt, label, message = end
                self._specials(cur, pt, float(self._row(cur.t) @ (pt.u - cur.u)))
                self._append(pt, label)
                return self._finish(clock, True, message)
            crossed = self._crossed_bound(cur, new)
            if crossed is not None:
                k, bound = crossed
                try:
                    new = self._on_bound(cur, new, k, bound)
                except FAILURES as exc:
                    self.curve.points[-1].label = "MX"
                    return self._finish(clock, False, f"no point on the bound {bound}: {exc}")
                self._specials(cur, new, float(self._row(cur.t) @ (new.u - cur.u)))
                self._append(new, "UZ")
                return self._finish(clock, True, f"reached the bound {self.names[k]} = {bound}")
            self._specials(cur, new, steps.ds)
            cur = self._accept(new)
            self._append(cur, None)
            n_regular += 1
            steps.accept(iterations, refreshed, angle)

    # --- pieces -------------------------------------------------------------------------
    def _newton(self, guess: Array, row: Array, c: float, lu: Optional[tuple] = None
                ) -> tuple[Array, int, int]:
        opts = self.opts.steps
        # Broyden's updates: on the gear's Hopf curve 146 points instead of 159, 18 % fewer
        # Jacobians (the steps grow where the corrector converges within its target)
        res = solve_bordered(self.dsys, guess, row, c, opts.newton_tol, opts.residual_tol,
                             opts.max_newton_iter, lu, broyden=self.weights ** 2)
        self.newton_iterations += res.iterations
        if not res.converged:
            raise StepFailure(res.message)
        return res.u, res.iterations, res.jacobian_updates

    def _point(self, u: Array, t_ref: Array, H_u: Optional[Array] = None) -> CurveState:
        H_u = self.dsys.H_u(u) if H_u is None else H_u
        return self._state(u, H_u, *self._chord(H_u, t_ref))

    def _row(self, t: Array) -> Array:
        """The W-inner product with t as a row: row(t) . du is du's arclength along t."""
        return t * self.weights ** 2

    def _tangent(self, H_u: Array, t_ref: Array) -> Array:
        """The null vector t of H_u with |t|_W = 1, oriented like t_ref in the W-product."""
        t = ev.tangent(H_u, self._row(t_ref))
        return t / np.linalg.norm(t * self.weights)

    def _chord(self, H_u: Array, t_ref: Array) -> tuple[Array, tuple]:
        """The tangent at a point of Jacobian H_u and the factored chord matrix of the
        step from it."""
        t = self._tangent(H_u, t_ref)
        return t, factor(bordered_matrix(H_u, self._row(t)))

    def _crossed_bound(self, cur: CurveState, new: CurveState) -> Optional[tuple[int, float]]:
        """The bound the segment leaves through first, as (parameter 0 or 1, value)."""
        first = None
        for k in (0, 1):
            j = cur.u.size - 2 + k
            a0, a1 = cur.u[j], new.u[j]
            for bound, outward in ((self.opts.p_min[k], -1.0), (self.opts.p_max[k], 1.0)):
                # a curve that starts on a bound and steps out of the box ends there at once
                leaves = a0 == bound and (a1 - bound) * outward > 0
                if (a1 - bound) * (a0 - bound) < 0 or (a1 == bound != a0) or leaves:
                    theta = (bound - a0) / (a1 - a0)
                    if first is None or theta < first[0]:
                        first = (theta, k, bound)
        return None if first is None else (first[1], first[2])

    def _on_bound(self, cur: CurveState, new: CurveState, k: int, bound: float) -> CurveState:
        j = cur.u.size - 2 + k
        theta = (bound - cur.u[j]) / (new.u[j] - cur.u[j])
        u, _, _ = self._newton(cur.u + theta * (new.u - cur.u), np.eye(cur.u.size)[j], bound)
        u[j] = bound  # exact, not within the Newton tolerance
        return self._point(u, cur.t)

    def _specials(self, a: CurveState, b: CurveState, s_end: float) -> None:
        """Locate the codimension-2 points between a and b and insert them in order."""
        tests = self._tests(a, b, s_end)
        at = self._segment(a, b, s_end)
        found = []
        for label, test in tests:
            try:
                found.append((self._root(at, test, a, s_end), label))
            except (*FAILURES, ValueError, RuntimeError) as exc:
                self.warnings.append(f"{label} between {a.u[-2:]} and {b.u[-2:]} "
                                     f"not located: {exc}")
        for s, label in sorted(found):
            self._append(at(s), label)

    def turning_test(self, a: CurveState, b: CurveState) -> list[tuple[str, Test]]:
        """(TP, test) if the a2 component of the tangent changes sign from a to b (a2 is
        extreme between them). The points along the segment carry a's tangent, so the
        test takes each one's own."""
        if (a.t[-1] < 0) == (b.t[-1] < 0):
            return []
        return [(TURNING_POINT, lambda s, pt: float(self._tangent(pt.H_u, a.t)[-1]))]

    def _segment(self, a: CurveState, b: CurveState, s_end: float
                 ) -> Callable[[float], CurveState]:
        """s -> the point of the curve at arclength s from a towards b (cached)."""
        cache: dict[float, CurveState] = {}

        def at(s: float) -> CurveState:
            if s not in cache:
                row = self._row(a.t)
                u, _, _ = self._newton(a.u + (s / s_end) * (b.u - a.u), row,
                                       float(row @ a.u) + s, a.lu)
                cache[s] = self._state(u, self.dsys.H_u(u), a.t, a.lu)
            return cache[s]
        return at

    def _root(self, at: Callable[[float], CurveState], test: Test, a: CurveState,
              s_end: float) -> float:
        """Brent's method on test(s, at(s)) over [0, s_end] (s in the W-norm)."""
        def psi(s: float) -> float:
            value = test(s, at(s))
            if value is None:
                raise StepFailure("test function undefined")
            return value
        scale = max(1.0, np.linalg.norm(a.u * self.weights, np.inf))
        return ev.bracketed_root(psi, 0.0, s_end, 1e-12 * scale, maxiter=200)

    def _finish(self, clock: float, success: bool, message: str) -> Any:
        c = self.curve
        c.success, c.message = success, message
        c.diagnostics = {"nfev": self.ext.nfev, "njev": self.ext.njev,
                         "newton_iterations": self.newton_iterations,
                         "rejected_steps": self.steps.rejected,
                         "seconds": time.perf_counter() - clock,
                         "warnings": list(self.warnings)}
        return c


def crossing_test(lam_a: complex, lam_b: complex, s_end: float) -> Test:
    """The real part of the eigenvalue (among the point's `eigs`) that goes from lam_a
    (s = 0) to lam_b (s = s_end): the one nearest the linear interpolation, as for HB on
    equilibria."""
    def re(s: float, pt: Any) -> float:
        target = lam_a + (lam_b - lam_a) * s / s_end
        return float(pt.eigs[np.argmin(np.abs(pt.eigs - target))].real)
    return re
