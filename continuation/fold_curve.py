"""Continuation of fold (LP) points in two parameters: `continue_fold` -> `FoldCurve`.

Defining system (the standard augmented one) on u = (x, v, a1, a2):
    f(x, a) = 0,   f_x v = 0,   v0 . v = 1
2n + 1 equations in 2n + 2 unknowns: a curve, regular through cusp and Bogdanov-Takens
points (where the curve of parameters has a cusp or meets a Hopf curve, but the curve in
u stays smooth). v0 is the null vector of the last accepted point, scaled so that
v0 . v = 1 there, so v can turn along the curve. Derivatives as for Hopf curves
(curve_continuation.py).

At every point, with v and the left null vector w of f_x both of unit length (w oriented
by continuity from point to point), the test functions of the codimension-2 points:
  CP  <w, f_xx(v, v)>: the quadratic coefficient of the fold vanishes (cusp);
  BT  <w, v>: a second eigenvalue reaches zero, the zero eigenvalue becomes a Jordan
      block, and the left and right null vectors become orthogonal (Bogdanov-Takens);
  ZH  the real part of a complex pair among the eigenvalues other than the zero one,
      followed from one point to the next as for double Hopf (zero-Hopf).
Between points their sign changes are located by Brent's method along the segment.
The fold coefficient a = <w, f_xx(v, v)> / (2 <w, v>) is reported at every point.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Optional

import numpy as np
import scipy.linalg as sla

from . import events as ev
from .branch import Branch, SpecialPoint
from .curve import FoldCurve, FoldCurvePoint
from .curve_continuation import (CurveContinuation, CurveState, CurveSystem, Test, crossing_test,
                                 unknown_weights)
from .normal_form import _Derivatives
from .options import FoldCurveOptions
from .system import EvaluationError, ExtendedSystem, System

Array = np.ndarray
# |<w, v>| below this (unit vectors): a Bogdanov-Takens point, where the fold coefficient
# (divided by <w, v>) is not defined. Away from BT, <w, v> is O(1).
BT_ORTHOGONAL = 1e-8


def fold_start(system: System, branch: Branch, fold: SpecialPoint) -> tuple[Array, Array]:
    """(x0, p0) for continue_fold from a fold (LP) point of an equilibrium branch."""
    values = {**branch.fixed, branch.parameter: fold.p}
    p0 = np.array([values[name] for name in system.parameter_names], dtype=float)
    return np.array(fold.x, dtype=float), p0


class FoldSystem(CurveSystem):
    """The defining system G(u) = 0 and its Jacobian G_u, (2n+1) x (2n+2)."""

    def __init__(self, ext: ExtendedSystem, i1: int, i2: int) -> None:
        super().__init__(ext, i1, i2)
        self.v0 = np.zeros(self.n)  # normalisation vector, set by the caller

    def split(self, u: Array) -> tuple[Array, Array, Array]:
        n = self.n
        return u[:n], u[n:2 * n], u[2 * n:]

    def H(self, u: Array) -> Array:
        x, v, a = self.split(u)
        p = self.params(a)
        return np.concatenate([self.ext.f_at(x, p), self.jv(x, p, v), [self.v0 @ v - 1.0]])

    def H_u(self, u: Array) -> Array:
        n = self.n
        x, v, a = self.split(u)
        p = self.params(a)
        G = np.zeros((2 * n + 1, 2 * n + 2))
        G[:n, :n] = G[n:2 * n, n:2 * n] = self.ext.jac_x_at(x, p)
        G[n:2 * n, :n] = self.d_jv_dx(x, p, v)
        f_a, (v_a,) = self.param_columns(x, p, (v,))
        G[:n, 2 * n:], G[n:2 * n, 2 * n:] = f_a, v_a
        G[2 * n, n:2 * n] = self.v0
        return G


def continue_fold(system: System, x0: Array, p0: Array, options: FoldCurveOptions,
                  progress: Optional[Callable[[int, float, float], None]] = None) -> FoldCurve:
    """Continue the fold point near (x0, p0) in two parameters.

    p0 is the full parameter vector; the point is first corrected with the second
    parameter fixed (the null vector of f_x at the guess starts the corrector).
    `progress`, if given, gets (point index, a1, a2) after every point.
    """
    return _FoldContinuation(system, x0, p0, options, progress).run()


@dataclass
class _Point(CurveState):
    w: Array = field(default_factory=lambda: np.zeros(0))   # unit left null vector of f_x
    bt: float = 0.0        # <w, v>, |v| = 1
    cp: Optional[float] = None   # <w, f_xx(v, v)>
    eigs: Array = field(default_factory=lambda: np.zeros(0, dtype=complex))
    others: Array = field(default_factory=lambda: np.zeros(0, dtype=complex))  # all but ~0


class _FoldContinuation(CurveContinuation):
    def __init__(self, system: System, x0: Array, p0: Array, options: FoldCurveOptions,
                 progress: Optional[Callable]) -> None:
        super().__init__(system, x0, p0, options, progress)
        self.dsys = FoldSystem(self.ext, self.i1, self.i2)
        self.curve = FoldCurve(list(self.names), self.fixed, list(system.state_names))
        self.weights = unknown_weights(2 * self.n + 2, options.scales)
        self.w_ref = np.zeros(self.n)  # orients w: that of the last accepted point

    def _start(self) -> _Point:
        n, i1, i2 = self.n, self.i1, self.i2
        # the singular vectors of the smallest singular value: null vectors at a fold
        U, _, Vt = np.linalg.svd(self.ext.jac_x_at(self.x0, self.p0))
        v0, self.w_ref = Vt[-1], U[:, -1]
        self.dsys.v0 = v0
        u0 = np.concatenate([self.x0, v0, [self.p0[i1], self.p0[i2]]])
        u, _, _ = self._newton(u0, np.eye(2 * n + 2)[-1], self.p0[i2])
        H_u = self.dsys.H_u(u)
        t = sla.qr(H_u.T)[0][:, -1]  # null vector of H_u
        if t[-1] * self.opts.direction < 0:
            t = -t
        return self._accept(self._point(u, t, H_u))

    def _state(self, u: Array, H_u: Array, t: Array, lu: tuple) -> _Point:
        """The point with w, the BT and CP test values and the eigenvalues of f_x."""
        n = self.n
        x, v, a = self.dsys.split(u)
        v = v / np.linalg.norm(v)
        J = H_u[:n, :n]
        # w from [[J^T, v], [w_ref^T, 0]] [w; g] = [0; 1]: regular while w . w_ref != 0
        # (v is never in range(J^T) = v^perp), so also at a Bogdanov-Takens point;
        # w . w_ref = 1 > 0 orients w like the last accepted point's
        K = np.block([[J.T, v[:, None]], [self.w_ref[None, :], np.zeros((1, 1))]])
        w = np.linalg.solve(K, np.append(np.zeros(n), 1.0))[:n]
        w /= np.linalg.norm(w)
        pt = _Point(u, H_u, t, lu, w, float(w @ v), self._cp(x, a, v, w))
        pt.eigs = np.linalg.eigvals(J)
        pt.others = np.delete(pt.eigs, int(np.argmin(np.abs(pt.eigs))))
        return pt

    def _cp(self, x: Array, a: Array, v: Array, w: Array) -> Optional[float]:
        """<w, f_xx(v, v)>, by Richardson-extrapolated second differences (normal_form)."""
        ext = ExtendedSystem(self.system, self.dsys.params(a), self.i1)
        try:
            h = self.opts.normal_form_step * max(1.0, np.linalg.norm(x, np.inf))
            return float(w @ _Derivatives(ext, x, float(a[0]), h).second(v))
        except EvaluationError as exc:
            self.warnings.append(f"no fold coefficient at {a}: {exc}")
            return None
        finally:
            self.ext.nfev += ext.nfev

    def _accept(self, pt: _Point) -> _Point:
        """Make the point's own null vector the normalisation vector v0 (v0 . v = 1) and
        its w the orientation of the next ones; the Jacobian changes only in its last row."""
        n = self.n
        v = pt.u[n:2 * n]
        self.dsys.v0 = v / (v @ v)
        self.w_ref = pt.w
        H_u = pt.H_u.copy()
        H_u[2 * n, n:2 * n] = self.dsys.v0
        t, lu = self._chord(H_u, pt.t)
        return replace(pt, H_u=H_u, t=t, lu=lu)

    def _tests(self, a: _Point, b: _Point, s_end: float) -> list[tuple[str, Test]]:
        tests: list[tuple[str, Test]] = []
        if self.opts.detect_cp and a.cp is not None and b.cp is not None \
                and (a.cp < 0) != (b.cp < 0):
            tests.append(("CP", lambda s, pt: pt.cp))
        if self.opts.detect_bt and (a.bt < 0) != (b.bt < 0):
            tests.append(("BT", lambda s, pt: pt.bt))
        if self.opts.detect_zh:
            tests += [("ZH", crossing_test(lam_a, lam_b, s_end))
                      for lam_a, lam_b in ev.hopf_crossings(a.others, b.others)]
        return tests

    def _append(self, pt: _Point, label: Optional[str]) -> None:
        x, _, a = self.dsys.split(pt.u)
        coefficient = None
        if pt.cp is not None and abs(pt.bt) > BT_ORTHOGONAL:
            coefficient = 0.5 * pt.cp / pt.bt
        self.curve.points.append(FoldCurvePoint(dict(zip(self.names, map(float, a))),
                                                x.copy(), coefficient, label))
        if self.progress is not None:
            self.progress(len(self.curve.points) - 1, float(a[0]), float(a[1]))
