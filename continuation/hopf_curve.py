"""Continuation of Hopf points in two parameters: `continue_hopf` -> `HopfCurve`.

Defining system (the standard augmented one) on u = (x, v_r, v_i, omega, a1, a2), with the
critical eigenvector v = v_r + i v_i:
    f(x, a) = 0,   f_x v_r + omega v_i = 0,   f_x v_i - omega v_r = 0     (f_x v = i omega v)
    Re(conj(w) . v) = 1,   Im(conj(w) . v) = 0                             (scale and phase)
3n + 2 equations in 3n + 3 unknowns: a curve, followed by the same pseudo-arclength
predictor, chord corrector and step control as equilibria. w is the eigenvector of the
last accepted point, scaled so that conj(w) . v = 1 there, so v can turn along the curve.

Residuals use f_x v by Richardson-extrapolated directional central differences (or the
system's jac_x); the corrector's matrix needs the second derivatives d(f_x v)/dx and
d(f_x v)/da, by differences of differences (curve_continuation.py, which also holds the
continuation loop shared with fold curves). At every point the first Lyapunov
coefficient is computed (normal_form.py) and the eigenvalues of f_x; between points, sign changes of l1
(generalised Hopf, GH), of det f_x (zero-Hopf, ZH) and of the real part of another complex
pair (double Hopf, HH) are located by Brent's method along the segment and inserted in the
points, and so are the turning points in a2 (TP, the nose of a stability boundary; see
curve_continuation.py). The curve ends where omega passes zero, at a Bogdanov-Takens
point (BT), located the same way (beyond it the real system would retrace the curve with
-omega).

The arclength weighs the parameters by HopfCurveOptions.scales and omega by omega_scale:
along a stability boundary omega may change by tens of rad/s while the parameters change
by a fraction of their ranges, and an unweighted step would be spent on omega alone.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Optional

import numpy as np
import scipy.linalg as sla

from . import events as ev
from .branch import Branch, SpecialPoint
from .curve import HopfCurve, HopfCurvePoint
from .curve_continuation import (CurveContinuation, CurveState, CurveSystem, Test, crossing_test,
                                 unknown_weights)
from .normal_form import CLEARLY_ABOVE, first_lyapunov, hopf_eigenvectors
from .options import HopfCurveOptions
from .system import EvaluationError, ExtendedSystem, System

Array = np.ndarray


def hopf_start(system: System, branch: Branch, hopf: SpecialPoint) -> tuple[Array, Array, float]:
    """(x0, p0, omega0) for continue_hopf from a Hopf point of an equilibrium branch."""
    values = {**branch.fixed, branch.parameter: hopf.p}
    p0 = np.array([values[name] for name in system.parameter_names], dtype=float)
    return np.array(hopf.x, dtype=float), p0, float(hopf.omega)


class HopfSystem(CurveSystem):
    """The defining system G(u) = 0 and its Jacobian G_u, (3n+2) x (3n+3)."""

    def __init__(self, ext: ExtendedSystem, i1: int, i2: int) -> None:
        super().__init__(ext, i1, i2)
        self.w = np.zeros(self.n, dtype=complex)  # normalisation vector, set by the caller

    def split(self, u: Array) -> tuple[Array, Array, Array, float, Array]:
        n = self.n
        return u[:n], u[n:2 * n], u[2 * n:3 * n], u[3 * n], u[3 * n + 1:]

    def H(self, u: Array) -> Array:
        x, vr, vi, om, a = self.split(u)
        p = self.params(a)
        c = np.vdot(self.w, vr + 1j * vi)
        return np.concatenate([self.ext.f_at(x, p), self.jv(x, p, vr) + om * vi,
                               self.jv(x, p, vi) - om * vr, [c.real - 1.0, c.imag]])

    def normalisation_rows(self) -> Array:
        n, wr, wi = self.n, self.w.real, self.w.imag
        rows = np.zeros((2, 3 * n + 3))
        rows[0, n:2 * n], rows[0, 2 * n:3 * n] = wr, wi
        rows[1, n:2 * n], rows[1, 2 * n:3 * n] = -wi, wr
        return rows

    def H_u(self, u: Array) -> Array:
        n = self.n
        x, vr, vi, om, a = self.split(u)
        p = self.params(a)
        J = self.ext.jac_x_at(x, p)
        G = np.zeros((3 * n + 2, 3 * n + 3))
        G[:n, :n] = J
        G[n:2 * n, n:2 * n] = G[2 * n:3 * n, 2 * n:3 * n] = J
        G[n:2 * n, 2 * n:3 * n] = om * np.eye(n)
        G[2 * n:3 * n, n:2 * n] = -om * np.eye(n)
        G[n:2 * n, 3 * n], G[2 * n:3 * n, 3 * n] = vi, -vr
        f_a, ((vr_x, vr_a), (vi_x, vi_a)) = self.jv_derivatives(x, p, (vr, vi))
        G[n:2 * n, :n], G[2 * n:3 * n, :n] = vr_x, vi_x
        G[:n, 3 * n + 1:], G[n:2 * n, 3 * n + 1:], G[2 * n:3 * n, 3 * n + 1:] = f_a, vr_a, vi_a
        G[3 * n:] = self.normalisation_rows()
        return G


def continue_hopf(system: System, x0: Array, p0: Array, omega0: float,
                  options: HopfCurveOptions,
                  progress: Optional[Callable[[int, float, float], None]] = None) -> HopfCurve:
    """Continue the Hopf point near (x0, p0) with frequency near omega0 in two parameters.

    p0 is the full parameter vector; the point is first corrected with the second
    parameter fixed. `progress`, if given, gets (point index, a1, a2) after every point.
    """
    return _HopfContinuation(system, x0, p0, omega0, options, progress).run()


def correct_hopf(system: System, x0: Array, p0: Array, omega0: float,
                 options: HopfCurveOptions) -> tuple[Array, Array, float]:
    """(x, p, omega) of the Hopf point near (x0, p0, omega0) with the second parameter
    fixed: the corrector of a curve's start alone (no tangent, l1 or eigenvalues), to check
    a point against a curve. Raises StepFailure or EvaluationError where it does not converge."""
    run = _HopfContinuation(system, x0, p0, omega0, options, None)
    x, _, _, om, a = run.dsys.split(run._corrected())
    return x, run.dsys.params(a), abs(float(om))


@dataclass
class _Point(CurveState):
    l1: Optional[float] = None
    eigs: Array = field(default_factory=lambda: np.zeros(0, dtype=complex))
    others: Array = field(default_factory=lambda: np.zeros(0, dtype=complex))  # all but +-i w
    det_sign: float = 0.0   # sign and log|.| of det f_x (ZH test)
    logdet: float = 0.0


class _HopfContinuation(CurveContinuation):
    end_failure = "omega changes sign but the Bogdanov-Takens point was not located"

    def __init__(self, system: System, x0: Array, p0: Array, omega0: float,
                 options: HopfCurveOptions, progress: Optional[Callable]) -> None:
        super().__init__(system, x0, p0, options, progress)
        self.omega0 = float(omega0)
        self.dsys = HopfSystem(self.ext, self.i1, self.i2)
        self.curve = HopfCurve(list(self.names), self.fixed, list(system.state_names))
        self.weights = unknown_weights(3 * self.n + 3, options.scales)
        if options.omega_scale is not None:
            self.weights[3 * self.n] = 1.0 / options.omega_scale

    def _failure_hint(self) -> str:
        """A curve that fails with its frequency near zero has (almost surely) run into a
        Bogdanov-Takens point, where the defining system is singular: say so."""
        omegas = self.curve.omega
        if omegas.size > 1 and omegas[-1] < 0.05 * omegas.max():
            return (f"; omega fell to {omegas[-1]:.3g} (from {omegas.max():.3g}): "
                    "near a Bogdanov-Takens point")
        return ""

    def _corrected(self) -> Array:
        """The start point u on the defining system, the second parameter fixed."""
        n, i1, i2 = self.n, self.i1, self.i2
        q, _ = hopf_eigenvectors(self.ext.jac_x_at(self.x0, self.p0), self.omega0)
        self.dsys.w = q  # conj(q) . q = 1
        u0 = np.concatenate([self.x0, q.real, q.imag, [self.omega0, self.p0[i1], self.p0[i2]]])
        fix_a2 = np.eye(3 * n + 3)[-1]
        return self._newton(u0, fix_a2, self.p0[i2])[0]

    def _start(self) -> _Point:
        u = self._corrected()
        H_u = self.dsys.H_u(u)
        t = sla.qr(H_u.T)[0][:, -1]  # null vector of H_u
        if t[-1] * self.opts.direction < 0:
            t = -t
        return self._accept(self._point(u, t, H_u))

    def _state(self, u: Array, H_u: Array, t: Array, lu: tuple) -> _Point:
        """The point with l1, the eigenvalues of f_x (dense), those other than the
        critical pair, and det f_x."""
        n = self.n
        pt = _Point(u, H_u, t, lu, self._l1(u, H_u))
        J = H_u[:n, :n]
        om = abs(u[3 * n])
        pt.eigs = np.linalg.eigvals(J)
        critical = [int(np.argmin(np.abs(pt.eigs - 1j * om))),
                    int(np.argmin(np.abs(pt.eigs + 1j * om)))]
        pt.others = np.delete(pt.eigs, critical)
        pt.det_sign, pt.logdet = map(float, np.linalg.slogdet(J))
        return pt

    def _accept(self, pt: _Point) -> _Point:
        """Make the point's own eigenvector the normalisation vector w (conj(w) . v = 1),
        so that v may turn along the curve; the Jacobian changes only in its last rows."""
        n = self.n
        v = pt.u[n:2 * n] + 1j * pt.u[2 * n:3 * n]
        self.dsys.w = v / np.vdot(v, v).real
        H_u = pt.H_u.copy()
        H_u[3 * n:] = self.dsys.normalisation_rows()
        t, lu = self._chord(H_u, pt.t)
        return replace(pt, H_u=H_u, t=t, lu=lu)

    def _l1(self, u: Array, H_u: Array, factor: float = 1.0) -> Optional[float]:
        """l1 at the point, with the normal form's step times `factor`."""
        x, _, _, om, a = self.dsys.split(u)
        ext = ExtendedSystem(self.system, self.dsys.params(a), self.i1)
        try:
            return first_lyapunov(ext, x, float(a[0]), H_u[:self.n, :self.n], abs(om),
                                  factor * self.opts.normal_form_step)
        except (EvaluationError, np.linalg.LinAlgError) as exc:
            self.warnings.append(f"no first Lyapunov coefficient at {a}: {exc}")
            return None
        finally:
            self.ext.nfev += ext.nfev

    def _clearly_signed(self, pt: _Point) -> bool:
        """Whether l1's sign at pt is clearly above its error (as `criticality` asks): how
        far it moves at half and twice the step (normal_form.first_lyapunov_estimate). Asked
        only where l1 changes sign between two points, as it costs two more l1."""
        moved = [self._l1(pt.u, pt.H_u, factor) for factor in (0.5, 2.0)]
        if any(m is None for m in moved):
            return False
        return abs(pt.l1) > CLEARLY_ABOVE * max(abs(m - pt.l1) for m in moved)

    def _tests(self, a: _Point, b: _Point, s_end: float) -> list[tuple[str, Test]]:
        """GH  l1 changes sign, clearly above its error at both ends (noise about 0 along a
            curve of linear centres changes sign every few points);
        ZH  a real eigenvalue crosses zero (det f_x changes sign; the pair +-i omega
            contributes omega^2 > 0);
        HH  a second complex pair crosses the imaginary axis (its real part, followed
            from a to b as for HB on equilibria);
        TP  a2 is extreme (turning_test)."""
        tests: list[tuple[str, Test]] = []
        if self.opts.detect_gh and a.l1 is not None and b.l1 is not None \
                and (a.l1 < 0) != (b.l1 < 0) and self._clearly_signed(a) \
                and self._clearly_signed(b):
            tests.append(("GH", lambda s, pt: pt.l1))
        if self.opts.detect_zh and (a.det_sign < 0) != (b.det_sign < 0):
            tests.append(("ZH", lambda s, pt: pt.det_sign * np.exp(pt.logdet - a.logdet)))
        if self.opts.detect_hh:
            tests += [("HH", crossing_test(lam_a, lam_b, s_end))
                      for lam_a, lam_b in ev.hopf_crossings(a.others, b.others)]
        if self.opts.detect_tp:
            tests += self.turning_test(a, b)
        return tests

    def _end(self, a: _Point, b: _Point, s_end: float) -> Optional[tuple[_Point, str, str]]:
        """The point where omega passes zero between a and b: a Bogdanov-Takens point, the
        end of the Hopf curve (beyond it the standard system retraces the curve with
        -omega). None if omega keeps its sign."""
        j = 3 * self.n
        if (a.u[j] > 0) == (b.u[j] > 0):
            return None
        at = self._segment(a, b, s_end)
        bt = at(self._root(at, lambda s, pt: pt.u[j], a, s_end))
        return bt, "BT", "the Hopf curve ends at a Bogdanov-Takens point (omega = 0)"

    def _append(self, pt: _Point, label: Optional[str]) -> None:
        x, _, _, om, a = self.dsys.split(pt.u)
        self.curve.points.append(HopfCurvePoint(dict(zip(self.names, map(float, a))), x.copy(),
                                                abs(float(om)), pt.l1, label))
        if self.progress is not None:
            self.progress(len(self.curve.points) - 1, float(a[0]), float(a[1]))

