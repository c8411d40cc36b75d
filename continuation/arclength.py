"""Pseudo-arclength continuation of equilibria: `continue_equilibrium`.

Each step predicts along the unit tangent t of the last point, u = u0 + ds t, and corrects
on H(u) = 0, t . (u - u0) = ds (newton.solve_bordered, starting with the chord matrix
of the last point). The step adapts to the corrector's iteration count and to the angle
between consecutive tangents; a failed step (no convergence, or a model failure) is
retried shorter, down to ds_min, where the branch ends with label MX. Between accepted
points the test functions of events.py detect special points, which are located and
inserted in order. The branch ends exactly on a parameter bound (UZ) or at the point
budget (UZ).

Stability is judged with a tolerance: each eigenvalue's real part against its error bound
(eigen.eigenvalue_tolerances, from the Jacobian's own error). A point is stable, unstable
or neutral; an HB is reported only where a pair crosses from beyond its bound on one side
to beyond it on the other. A crossing that ends inside the band is located at once and
kept only once the pair leaves the band on the far side, so that the eigenvalues of an
undamped mode, which sit on the axis up to noise, give no Hopf points.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
import scipy.linalg as sla

from . import events as ev
from .branch import Branch, BranchPoint, SpecialPoint
from .eigen import EigenSolver, is_complex, stability, unstable_count
from .newton import StepFailure, bordered_matrix, factor, solve_bordered
from .normal_form import criticality, first_lyapunov_estimate
from .options import ContinuationOptions
from .step_control import StepControl
from .system import EvaluationError, ExtendedSystem, System, parameter_index

Array = np.ndarray
Progress = Callable[[int, float], None]

_CRITICAL = {"HB": 2, "LP": 1, "BP": 1}  # eigenvalues on the axis at each special point


def _inside(pt: ev.PointData, lam: complex) -> bool:
    """Whether the eigenvalue lam of pt lies on the imaginary axis within its error bound."""
    j = int(np.argmin(np.abs(pt.eigs - lam)))
    return abs(lam.real) <= pt.tol[j]


def _nearest_upper(pt: ev.PointData, lam: complex) -> Optional[int]:
    """Index of the complex eigenvalue (Im > 0) of pt nearest lam, None if it has none."""
    upper = [j for j, mu in enumerate(pt.eigs) if mu.imag > 0 and is_complex(mu)]
    return min(upper, key=lambda j: abs(pt.eigs[j] - lam)) if upper else None


@dataclass
class _OnAxis:
    """A complex eigenvalue (Im > 0) inside its error band at the last point, and the side
    it came from: the sign of its real part where it was last beyond the band (0: the
    branch started with it there)."""

    lam: complex
    entry: int


@dataclass
class _PendingHopf:
    """A located HB whose pair ended inside its band: kept when the pair leaves the band on
    the side opposite `entry`, dropped when it leaves on the same side or the branch ends."""

    special: SpecialPoint
    point: BranchPoint
    on_axis: _OnAxis


def continue_equilibrium(system: System, x0: Array, p0: Array,
                         options: ContinuationOptions,
                         progress: Optional[Progress] = None) -> Branch:
    """Continue the equilibrium through (x0, p0) in `options.parameter`.

    x0 need only be near an equilibrium (it is corrected at fixed p0 first); p0 is the full
    parameter vector, of which all but the continued component stay fixed. `progress`, if
    given, is called with (point index, parameter value) after every point.
    """
    return _Continuation(system, x0, p0, options, progress).run()


class _Continuation:
    def __init__(self, system: System, x0: Array, p0: Array, options: ContinuationOptions,
                 progress: Optional[Progress]) -> None:
        self.opts = options
        self.index = parameter_index(system, options.parameter)
        p0 = np.array(p0, dtype=float).reshape(-1)
        x0 = np.array(x0, dtype=float).reshape(-1)
        names = list(system.parameter_names)
        if p0.size != len(names) or x0.size != system.n:
            raise ValueError(f"x0 has {x0.size} of {system.n} states, "
                             f"p0 {p0.size} of {len(names)} parameters")
        if not options.p_min <= p0[self.index] <= options.p_max:
            raise ValueError(f"start {names[self.index]} = {p0[self.index]} outside "
                             f"[{options.p_min}, {options.p_max}]")
        self.ext = ExtendedSystem(system, p0, self.index)
        self.eig = EigenSolver(system.n, options)
        self.u0 = np.append(x0, p0[self.index])
        self.progress = progress
        self.branch = Branch(parameter=names[self.index],
                             fixed={k: float(v) for i, (k, v) in enumerate(zip(names, p0))
                                    if i != self.index},
                             state_names=list(system.state_names))
        self.e_lam = np.eye(system.n + 1)[-1]
        self.newton_iterations = 0
        self.jacobian_updates = 0
        self.steps = StepControl(options.steps)
        self.warnings: list[str] = []
        self.n_regular = 0
        self.on_axis: list[_OnAxis] = []
        self.pending: list[_PendingHopf] = []
        self.special_points: dict[int, BranchPoint] = {}  # id(special) -> its point
        self.last: Optional[ev.PointData] = None  # the last regular point

    # --- the run -----------------------------------------------------------------------
    def run(self) -> Branch:
        clock = time.perf_counter()
        try:
            cur = self._start()
        except (EvaluationError, StepFailure, np.linalg.LinAlgError) as exc:
            return self._finish(clock, False, f"no start point: {exc}", end="failed")
        self._append(cur, "EP")
        steps, budget = self.steps, self.opts.steps.max_points
        while True:
            if self.n_regular >= budget:
                self._relabel_last("UZ")
                return self._finish(clock, True, f"point budget of {budget} reached "
                                    f"at {self.branch.parameter} = {cur.u[-1]:.10g}, before a bound",
                                    end="budget")
            try:
                new, iterations, refreshed = self._step(cur, steps.ds)
            except (EvaluationError, StepFailure, np.linalg.LinAlgError) as exc:
                # a step that failed past a bound (an FMU may refuse values beyond its
                # declared range) ends on the bound if a point there can be found; else it is
                # retried shorter, as any failed step
                predicted = cur.u + steps.ds * cur.t
                bound = self._crossed_bound(predicted)
                if bound is not None:
                    try:
                        return self._end_on_bound(clock, cur, self._on_bound(cur, predicted, bound))
                    except (EvaluationError, StepFailure, np.linalg.LinAlgError):
                        pass
                if not steps.retry_after_failure():
                    self._relabel_last("MX")
                    return self._finish(clock, False,
                                        f"corrector failed at the minimum step {steps.ds:.3g}: {exc}",
                                        end="failed")
                continue
            angle = float(np.arccos(np.clip(cur.t @ new.t, -1.0, 1.0)))
            if steps.too_sharp(angle):
                continue
            bound = self._crossed_bound(new.u)
            if bound is not None:
                try:
                    last = self._on_bound(cur, new.u, bound)
                except (EvaluationError, StepFailure, np.linalg.LinAlgError) as exc:
                    self._relabel_last("MX")
                    return self._finish(clock, False, f"no point on the bound {bound}: {exc}",
                                        end="failed")
                return self._end_on_bound(clock, cur, last)
            self._special_points(cur, new, steps.ds)
            self._append(new, None)
            cur = new
            steps.accept(iterations, refreshed, angle)

    def _newton(self, guess: Array, row: Array, c: float, lu: Optional[tuple] = None
                ) -> tuple[Array, int, int]:
        opts = self.opts.steps
        res = solve_bordered(self.ext, guess, row, c, opts.newton_tol, opts.residual_tol,
                             opts.max_newton_iter, lu)
        self.jacobian_updates += res.jacobian_updates
        self.newton_iterations += res.iterations
        if not res.converged:
            raise StepFailure(res.message)
        return res.u, res.iterations, res.jacobian_updates

    def _spectrum(self, J: Array) -> tuple[Array, Array]:
        """Eigenvalues of J and their error bounds."""
        return self.eig.with_tolerances(J, self.ext.jacobian_relative_error(),
                                        getattr(self.ext.system, "jacobian_noise", None))

    def _point(self, u: Array, t_ref: Array, H_u: Optional[Array] = None) -> ev.PointData:
        H_u = self.ext.H_u(u) if H_u is None else H_u
        t = ev.tangent(H_u, t_ref)
        lu = factor(bordered_matrix(H_u, t))
        sign, logdet = ev.lu_det(lu)
        eigs, tol = self._spectrum(H_u[:, :-1])
        return ev.PointData(u, H_u, t, lu, sign, logdet, eigs, tol)

    def _start(self) -> ev.PointData:
        u, _, _ = self._newton(self.u0, self.e_lam, self.u0[-1])
        H_u = self.ext.H_u(u)
        # the null vector of H_u: last column of Q in H_u^T = QR (works at a fold too)
        t = sla.qr(H_u.T)[0][:, -1]
        if t[-1] * self.opts.direction < 0:
            t = -t
        return self._point(u, t, H_u)

    def _step(self, cur: ev.PointData, ds: float) -> tuple[ev.PointData, int, int]:
        u, iterations, refreshed = self._newton(cur.u + ds * cur.t, cur.t,
                                                float(cur.t @ cur.u) + ds, cur.lu)
        return self._point(u, cur.t), iterations, refreshed

    def _crossed_bound(self, u: Array) -> Optional[float]:
        """The bound of the parameter range that u (a point, or a predicted one) is beyond."""
        lam = u[-1]
        return self.opts.p_max if lam > self.opts.p_max else self.opts.p_min if \
            lam < self.opts.p_min else None

    def _on_bound(self, cur: ev.PointData, beyond: Array, bound: float) -> ev.PointData:
        """The point on the bound between cur and `beyond` (a point past it, or a predicted
        one), the parameter fixed there."""
        theta = (bound - cur.u[-1]) / (beyond[-1] - cur.u[-1])
        u, _, _ = self._newton(cur.u + theta * (beyond - cur.u), self.e_lam, bound)
        u[-1] = bound  # exact, not within the Newton tolerance
        return self._point(u, cur.t)

    def _end_on_bound(self, clock: float, cur: ev.PointData, last: ev.PointData) -> Branch:
        """The branch ended at `last`, on a bound: the special points between cur and it."""
        self._special_points(cur, last, float(cur.t @ (last.u - cur.u)))
        self._append(last, "UZ")
        return self._finish(clock, True, f"reached the bound {self.branch.parameter} = "
                            f"{last.u[-1]:.10g}", end="bound")

    def _special_points(self, a: ev.PointData, b: ev.PointData, s_end: float) -> None:
        found, pending = [], []
        for event in ev.detect(a, b, self.opts.detect_fold, self.opts.detect_bp,
                               self.opts.detect_hopf):
            entry = self._hopf_entry(event, a, b) if event.label == "HB" else None
            if entry == 0:
                continue
            try:
                located = self._locate(event, a, b, s_end)
            except (EvaluationError, StepFailure, np.linalg.LinAlgError, ValueError,
                    RuntimeError) as exc:
                self.warnings.append(f"{event.label} between {self.branch.parameter} = "
                                     f"{a.u[-1]:.10g} and {b.u[-1]:.10g} not located: {exc}")
                continue
            found.append(located)
            if entry is not None and entry != 2:  # the pair ends inside its band at b
                pending.append(_PendingHopf(located[2], located[1], _OnAxis(event.pair[1], entry)))
        self._check_counts(a, b, [special.label for _, _, special in found])
        for s, point, special in sorted(found, key=lambda item: item[0]):
            self.special_points[id(special)] = point
            self.branch.points.append(point)
            self.branch.special.append(special)
        self.pending += pending

    def _hopf_entry(self, event: ev.Event, a: ev.PointData, b: ev.PointData) -> int:
        """How a pair whose real part changes sign between a and b crosses the axis, judged
        against the eigenvalues' error bounds: 2 from beyond the band on one side to beyond
        it on the other (an HB); 0 not a crossing (inside the band at both ends, or back to
        the side it came from); else -1 or +1, the side it came from, when it ends inside
        the band at b (an HB to confirm later)."""
        lam_a, lam_b = event.pair
        inside_a, inside_b = _inside(a, lam_a), _inside(b, lam_b)
        if inside_a:
            entry = self._entry_of(lam_a)
            if inside_b or entry != -np.sign(lam_b.real):
                return 0
            return 2
        return int(np.sign(lam_a.real)) if inside_b else 2

    def _entry_of(self, lam: complex) -> int:
        """The side an eigenvalue inside its band at the last point came from."""
        if not self.on_axis:
            return 0
        nearest = min(self.on_axis, key=lambda o: abs(o.lam - lam))
        return nearest.entry if abs(nearest.lam - lam) <= 1e-6 * max(1.0, abs(lam)) else 0

    def _follow_axis(self, a: Optional[ev.PointData], b: ev.PointData) -> None:
        """Update the pairs inside their bands (a -> b), and settle the pending HBs whose
        pair has left its band at b."""
        for pend in list(self.pending):
            j = _nearest_upper(b, pend.on_axis.lam)
            if j is None:
                continue
            lam = complex(b.eigs[j])
            if abs(lam.real) <= b.tol[j]:
                pend.on_axis.lam = lam
            else:
                self.pending.remove(pend)
                if np.sign(lam.real) == pend.on_axis.entry:
                    self._drop(pend, f"back to its side at {self.branch.parameter} = {b.u[-1]:.10g}")
        on_axis = []
        for j, lam in enumerate(b.eigs):
            if lam.imag <= 0 or not is_complex(lam) or abs(lam.real) > b.tol[j]:
                continue
            entry = 0
            if a is not None:
                i = int(np.argmin(np.abs(a.eigs - lam)))
                before = complex(a.eigs[i])
                entry = self._entry_of(before) if abs(before.real) <= a.tol[i] else int(np.sign(before.real))
            on_axis.append(_OnAxis(complex(lam), entry))
        self.on_axis = on_axis

    def _drop(self, pend: _PendingHopf, why: str) -> None:
        """Remove a pending HB and its point: the pair touched the axis but did not cross."""
        # by identity: the dataclasses hold arrays, so == does not compare them
        self.branch.special[:] = [sp for sp in self.branch.special if sp is not pend.special]
        self.branch.points[:] = [pt for pt in self.branch.points if pt is not pend.point]
        del self.special_points[id(pend.special)]
        self.warnings.append(f"HB at {self.branch.parameter} = {pend.special.p:.10g} not "
                             f"reported: the pair reached the imaginary axis within its error "
                             f"bound and went {why}")

    def _check_counts(self, a: ev.PointData, b: ev.PointData, labels: list[str]) -> None:
        """Each located HB changes the number of unstable eigenvalues by 2, each LP or BP
        by 1 (a pair turning real or complex changes neither): a change these do not
        explain means a special point was missed (two crossings within one step, or
        detection switched off). Say so. Not checked where an eigenvalue sits on the axis
        within its error bound at either end (its crossing may be counted elsewhere)."""
        if any(np.any(np.abs(pt.eigs.real) <= pt.tol) for pt in (a, b)):
            return
        change = unstable_count(b.eigs) - unstable_count(a.eigs)
        n_hb, n_real = labels.count("HB"), labels.count("LP") + labels.count("BP")
        if abs(change) > 2 * n_hb + n_real or (change - n_real) % 2:
            self.warnings.append(
                f"between {self.branch.parameter} = {a.u[-1]:.10g} and {b.u[-1]:.10g} the "
                f"number of unstable eigenvalues changed by {change}, which the located "
                f"special points ({', '.join(labels) or 'none'}) do not explain")

    def _locate(self, event: ev.Event, a: ev.PointData, b: ev.PointData, s_end: float
                ) -> tuple[float, BranchPoint, SpecialPoint]:
        cache: dict[float, tuple[Array, Array]] = {}

        def solve(s: float) -> tuple[Array, Array]:
            if s not in cache:
                guess = a.u + (s / s_end) * (b.u - a.u)  # secant guess on the segment
                u, _, _ = self._newton(guess, a.t, float(a.t @ a.u) + s, a.lu)
                cache[s] = (u, self.ext.H_u(u))
            return cache[s]

        psi = ev.test_function(event, a, s_end, self.eig)
        xtol = 1e-12 * max(1.0, np.linalg.norm(a.u, np.inf))
        s = ev.locate(lambda s: psi(s, solve(s)[1]), s_end, xtol)
        u, H_u = solve(s)
        J = H_u[:, :-1]
        eigs, tol = self._spectrum(J)
        x, lam = u[:-1], float(u[-1])
        special = SpecialPoint(event.label, lam, x.copy())
        if event.label == "HB":
            lam_a, lam_b = event.pair
            crit = self.eig.nearest(J, lam_a + (lam_b - lam_a) * s / s_end)
            special.omega = abs(crit.imag)
            try:
                l1, err = first_lyapunov_estimate(self.ext, x, lam, J, special.omega,
                                                  self.opts.normal_form_step)
                special.first_lyapunov, special.first_lyapunov_error = l1, err
                special.criticality = criticality(l1, err)
            except (EvaluationError, np.linalg.LinAlgError) as exc:
                self.warnings.append(f"HB at {lam:.10g}: no first Lyapunov coefficient: {exc}")
        kind = stability(eigs, tol, _CRITICAL[event.label])
        point = BranchPoint(lam, x.copy(), eigs, kind == "stable", event.label, kind)
        return s, point, special

    def _append(self, pt: ev.PointData, label: Optional[str]) -> None:
        kind = stability(pt.eigs, pt.tol)
        self.branch.points.append(BranchPoint(float(pt.u[-1]), pt.u[:-1].copy(), pt.eigs,
                                              kind == "stable", label, kind))
        self._follow_axis(self.last, pt)
        self.last = pt
        self.n_regular += 1
        if self.progress is not None:
            self.progress(len(self.branch.points) - 1, float(pt.u[-1]))

    def _relabel_last(self, label: str) -> None:
        self.branch.points[-1].label = label

    def _finish(self, clock: float, success: bool, message: str, end: str) -> Branch:
        """The branch with its diagnostics; `end` is how it ended: 'bound', 'budget' (the
        point budget ran out first) or 'failed'."""
        if not self.eig.dense and self.eig.min_depth == 0.0:
            self.warnings.append("ARPACK did not cover the imaginary axis at some point: "
                                 "stability there rests on the eigenvalues it found")
        for pend in self.pending:
            self._drop(pend, "no further: it was still there at the end of the branch")
        b = self.branch
        where = {id(pt): i for i, pt in enumerate(b.points)}
        for special in b.special:
            special.index = where[id(self.special_points[id(special)])]
        counts = {kind: sum(pt.stability == kind for pt in b.points)
                  for kind in ("stable", "unstable", "neutral")}
        if counts["neutral"]:
            self.warnings.append(f"{counts['neutral']} of {len(b.points)} points are neutral: "
                                 "eigenvalues on the imaginary axis within their error bound "
                                 "(an undamped mode or a conserved quantity?); stability is "
                                 "not decided there")
        b.success, b.message = success, message
        b.diagnostics = {
            "nfev": self.ext.nfev, "njev": self.ext.njev,
            "newton_iterations": self.newton_iterations,
            "jacobian_updates": self.jacobian_updates,
            "rejected_steps": self.steps.rejected,
            "eigen_solver": "dense" if self.eig.dense else "arpack-shift-invert",
            **({} if self.eig.dense else {"arpack_shifts": self.eig.shifts,
                                           "eigen_band_depth": self.eig.min_depth}),
            "seconds": time.perf_counter() - clock,
            "stability": counts,
            "end": end,
            "warnings": list(self.warnings),
        }
        return b
