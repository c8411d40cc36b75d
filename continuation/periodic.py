"""Continuation of periodic orbits (limit cycles) in one parameter: `continue_cycles`
(the family born at a Hopf point), `continue_cycles_from_orbit` (from a computed orbit,
e.g. one period of a time simulation) and `resume_cycles` (from a checkpoint).

Orbits are discretised by orthogonal collocation (collocation.py) and continued by
pseudo-arclength in u = (x(.), T, p) with the inner product
<u, v> = int_0^1 <x_u, x_v> ds + T_u T_v + p_u p_v. Each step predicts along the unit
tangent and corrects by Newton on the collocation, periodicity and integral phase
conditions (the phase against the previous orbit) and the arclength condition, with the
block-assembled Jacobian factorised by condensation (collocation.py). The chord corrector's
matrix is the linearisations at the last two orbits extrapolated to the predicted one, its
steps improved by Broyden's rank-one updates: a step costs function evaluations and one
Jacobian, at the new orbit, for its tangent and multipliers (on an FMU a Jacobian at all
collocation points costs 25 times their function evaluations); a step whose secant already
turns too far is rejected before that Jacobian. Every few points the mesh is redistributed
to equidistribute the collocation error estimate, which keeps a fixed number of intervals
accurate on orbits with fast layers (relaxation oscillations); the linearisations are then
interpolated to the new mesh. Every converged orbit gets its Floquet multipliers, their
resolution by the mesh and its stability (floquet.py).

With `scales` (an FMU's nominal values) every norm, inner product and tolerance measures
state i in units of scales[i]; otherwise a state of large units (a force in newtons) takes
up the whole arclength and the steps stall.

A family born at one Hopf point often dies at another: its amplitude returns to zero and,
continued further, the orbit would pass through the equilibrium and come out turned over
(the same orbits again, the parameter running back). The family ends there instead: when
the oscillation of a corrected orbit points against the previous one's (or has all but
vanished), the Hopf point is located on the equilibria (Newton on f = 0, Brent on the real
part of the eigenvalue nearest 2 pi i / T) and becomes the last point, label HB. The test
comes before the tangent-angle test: the tangent of an orbit past the Hopf point points back,
so that test would reject the step and halve it, again and again towards the Hopf point
(on the gear 17 of 57 steps after the orbit at 4 % of the largest amplitude, each halving
costing one or two orbits with their Jacobians).

An interrupted or budget-limited family keeps a checkpoint (the mesh, the last orbit, its
tangent, the step size and the counts), from which `resume_cycles` continues exactly as
the uninterrupted run would have.

Special points along the family, detected between consecutive points and located by
Brent's method on the arclength of the segment (with the resolved multipliers):
  LPC  the parameter component of the tangent changes sign (fold of cycles);
  PD   a real multiplier crosses -1: Re prod (1 + mu) / (1 + |mu|) changes sign;
  NS   the number of non-real multipliers outside the unit circle changes; located on
       |mu| - 1 of the crossing multiplier, followed from one end of the segment.

Example (the Brusselator's cycles, from the Hopf point of its equilibrium branch)::

    from dataclasses import replace
    from continuation import CYCLE_STEPS, CycleOptions, continue_cycles, plot_cycle_amplitude

    hopf = branch.special_of("HB")[0]            # from continue_equilibrium, parameter B
    options = CycleOptions(parameter="B", p_max=6.0,
                           steps=replace(CYCLE_STEPS, ds=0.01, ds_max=0.1))
    cycles = continue_cycles(system, hopf.x, np.array([2.0, hopf.p]), hopf.omega, options)
    cycles.p, cycles.period, cycles.amplitude    # per point; cycles.special: HB, LPC, PD, NS
    document = cycles.to_dict()                  # the cycles.json document
    ax = plot_cycle_amplitude(cycles, "X")       # stable solid, unstable dashed
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from .collocation import Collocation, CondensedCore, CondensedLU, Evaluation
from .cycle import CycleBranch, CyclePoint, CycleSpecialPoint
from .events import bracketed_root
from .floquet import (critical_multiplier, is_stable_cycle, ns_count, ns_pair, pd_test, resolution,
                      split_trivial, unresolved_modes)
from .newton import STAGNATION, Broyden, StepFailure
from .options import CycleOptions
from .step_control import StepControl
from .system import EvaluationError, ExtendedSystem, System, parameter_index

Array = np.ndarray
Progress = Callable[[int, float], None]
OnPoint = Callable[[CycleBranch], None]

# A Newton iteration whose residual grows this much over the first is diverging.
DIVERGENCE = 1e6
# A trivial multiplier further than this from 1 means the mesh is too coarse for the orbit.
TRIVIAL_WARN = 1e-3
# A new orbit whose oscillation is below this fraction of the previous one's has reached
# the equilibrium (a corrector may also land on the constant orbit there).
ZERO_AMPLITUDE = 1e-3
# The parameter's part of a unit tangent below this (ten times the corrector's tolerance) is
# noise, as along a vertical family (1e-14 there): no fold is read from its sign.
LPC_FLOOR = 1e-9


@dataclass
class _Linearisation:
    """The Jacobian at a converged orbit u, on the mesh it converged on (core.coll)."""

    core: Evaluation
    u: Array


@dataclass
class _Point:
    """A converged orbit with what the next step and the test functions need."""

    u: Array
    t: Array               # unit tangent, oriented along the direction of continuation
    multipliers: Array
    resolved: Array        # which multipliers the mesh resolves
    stable: bool = False
    lin: Optional[_Linearisation] = None  # kept when the mesh is adapted to the orbit
    lu: Optional[CondensedLU] = None  # [lin; phase(own orbit); <t, .>] once factorised


def continue_cycles(system: System, x_hopf: Array, p_hopf: Array, omega: float,
                    options: CycleOptions, progress: Optional[Progress] = None,
                    on_point: Optional[OnPoint] = None) -> CycleBranch:
    """Continue the family of periodic orbits born at the Hopf point (x_hopf, p_hopf).

    p_hopf is the full parameter vector; omega > 0 the Hopf frequency. The critical
    eigenvector q is the eigenvector of f_x(x_hopf, p_hopf) nearest i omega. The first
    orbit is corrected from x_hopf + amplitude0 Re(q e^(2 pi i s)), T = 2 pi / omega, with
    its first-harmonic content fixed by the arclength condition, so the family leaves the
    equilibrium on whichever side of the Hopf point the cycles exist. The first point of
    the result is the Hopf point itself (label HB, amplitude 0). `progress`, if given, is
    called with (point index, parameter value) after every point; `on_point` with the
    branch after every regular point, its checkpoint up to date (to write it as it grows).
    """
    run = _CycleContinuation(system, p_hopf, options, progress, on_point)
    return run.run(lambda: run.start_at_hopf(np.asarray(x_hopf, float), float(omega)))


def continue_cycles_from_orbit(system: System, t: Array, x: Array, p: Array,
                               options: CycleOptions, progress: Optional[Progress] = None,
                               on_point: Optional[OnPoint] = None) -> CycleBranch:
    """Continue the family through a known periodic orbit, e.g. one period of a time
    simulation: samples x[k] (shape (len(t), n)) at increasing times t[k] covering one
    period, t[-1] - t[0] the period guess. The orbit is first corrected at fixed p (the
    full parameter vector), then continued in `options.direction` (label EP at the start).
    """
    run = _CycleContinuation(system, p, options, progress, on_point)
    return run.run(lambda: run.start_at_orbit(np.asarray(t, float), np.asarray(x, float)))


def resume_cycles(system: System, branch: CycleBranch, options: CycleOptions,
                  progress: Optional[Progress] = None, on_point: Optional[OnPoint] = None
                  ) -> CycleBranch:
    """Continue `branch` (interrupted, or out of points) from its checkpoint: the points
    the uninterrupted run would have found with `options` are appended to it (the same
    options as before; max_points counts the points already there)."""
    cp = branch.checkpoint
    if cp is None:
        raise ValueError(f"the family in {branch.parameter} has no checkpoint: it has ended "
                         f"({branch.message or 'no message'})")
    names = list(system.parameter_names)
    missing = [k for k in names if k != branch.parameter and k not in branch.fixed]
    if names[parameter_index(system, options.parameter)] != branch.parameter or missing:
        raise ValueError(f"the family in {branch.parameter} with {sorted(branch.fixed)} fixed "
                         f"does not fit options.parameter = {options.parameter!r} and the "
                         f"system's parameters {names}")
    p = np.array([cp["u"][-1] if k == branch.parameter else branch.fixed[k] for k in names])
    run = _CycleContinuation(system, p, options, progress, on_point, branch)
    return run.run(lambda: run.start_at_checkpoint(cp))


class _CycleContinuation:
    def __init__(self, system: System, p0: Array, options: CycleOptions,
                 progress: Optional[Progress], on_point: Optional[OnPoint] = None,
                 branch: Optional[CycleBranch] = None) -> None:
        self.opts = options
        self.index = parameter_index(system, options.parameter)
        p0 = np.array(p0, dtype=float).reshape(-1)
        names = list(system.parameter_names)
        if p0.size != len(names):
            raise ValueError(f"p has {p0.size} of {len(names)} parameters")
        if not options.p_min <= p0[self.index] <= options.p_max:
            raise ValueError(f"start {names[self.index]} = {p0[self.index]} outside "
                             f"[{options.p_min}, {options.p_max}]")
        self.n = int(system.n)
        self.scales = np.asarray(options.scales if options.scales is not None else np.ones(self.n),
                                 dtype=float)
        if self.scales.shape != (self.n,):
            raise ValueError(f"scales has {self.scales.size} values for {self.n} states")
        self.ext = ExtendedSystem(system, p0, self.index)
        self.coll = Collocation(self.n, options.ntst, options.ncol, scales=self.scales)
        self.lam0 = float(p0[self.index])
        self.e_lam = np.zeros(self.coll.size)  # the row that fixes the parameter
        self.e_lam[self.coll.ilam] = 1.0
        self.progress = progress
        self.on_point = on_point
        self.branch = branch if branch is not None else CycleBranch(
            parameter=names[self.index],
            fixed={k: float(v) for i, (k, v) in enumerate(zip(names, p0)) if i != self.index},
            state_names=list(system.state_names))
        self.newton_iterations = 0
        self.jacobian_updates = 0
        self.steps = StepControl(options.steps)
        self.n_regular = 0
        self.worst_trivial = 0.0
        self.warnings: list[str] = []
        self.earlier_seconds = 0.0  # of the runs before a resumed one
        # the linearisation at the point before the current one, and the step between them
        self.previous: Optional[_Linearisation] = None
        self.last_ds = 0.0

    # --- the run -----------------------------------------------------------------------
    def run(self, start: Callable[[], _Point]) -> CycleBranch:
        clock = time.perf_counter()
        try:
            cur = start()
        except (EvaluationError, StepFailure, np.linalg.LinAlgError, RuntimeError) as exc:
            return self._finish(clock, False, f"no start orbit: {exc}", "start")
        self._checkpoint(cur, clock)
        steps, budget = self.steps, self.opts.steps.max_points
        while True:
            if self.n_regular >= budget:
                self.branch.points[-1].label = "UZ"
                return self._finish(clock, True, f"point budget of {budget} reached",
                                    "budget")
            try:
                u, core, iterations = self._correct(cur, steps.ds)
                # the tangent turns about twice as far as the secant: a step whose secant
                # turned too far is rejected before the Jacobian at its orbit
                if steps.too_sharp(2.0 * self._secant_angle(cur, u)):
                    continue
                if self.opts.end_at_hopf and self._through_equilibrium(cur.u, u):
                    return self._end_at_hopf(clock, cur.u, u)
                new = self._point(u, core, cur.t)
            except (EvaluationError, StepFailure, np.linalg.LinAlgError, RuntimeError) as exc:
                if not steps.retry_after_failure():
                    self.branch.points[-1].label = "MX"
                    return self._finish(clock, False, f"corrector failed at the minimum step "
                                        f"{steps.ds:.3g}: {exc}", "failure")
                continue
            angle = float(np.arccos(np.clip(self.coll.inner(cur.t, new.t), -1.0, 1.0)))
            if steps.too_sharp(angle):
                continue
            lam = new.u[self.coll.ilam]
            if not self.opts.p_min <= lam <= self.opts.p_max:
                bound = self.opts.p_max if lam > self.opts.p_max else self.opts.p_min
                try:
                    new = self._on_bound(cur, new, bound)
                except (EvaluationError, StepFailure, np.linalg.LinAlgError,
                        RuntimeError) as exc:
                    self.branch.points[-1].label = "MX"
                    return self._finish(clock, False, f"no orbit on the bound {bound}: {exc}",
                                        "failure")
                self._special_points(cur, new, self.coll.inner(cur.t, new.u - cur.u))
                self._append(new, "UZ")
                return self._finish(clock, True,
                                    f"reached the bound {self.branch.parameter} = {bound}", "bound")
            self._special_points(cur, new, steps.ds)
            self._append(new, None)
            self.previous, self.last_ds = cur.lin, steps.ds
            cur = new
            if self.opts.adapt_every and self.n_regular % self.opts.adapt_every == 0:
                cur = self._remesh(cur)
            steps.accept(iterations, 0, angle)  # every Newton step of a cycle is a full one
            self._checkpoint(cur, clock)

    # --- starts ------------------------------------------------------------------------
    def start_at_hopf(self, x_hopf: Array, omega: float) -> _Point:
        if x_hopf.shape != (self.n,) or not omega > 0:
            raise ValueError(f"need x_hopf of {self.n} states and omega > 0")
        coll = self.coll
        eigs, vecs = np.linalg.eig(self.ext.jac_x(x_hopf, self.lam0))
        q = vecs[:, int(np.argmin(np.abs(eigs - 1j * omega)))]
        q = q / np.linalg.norm(q / self.scales)
        period = 2.0 * np.pi / omega
        # the equilibrium as a (constant) orbit, and the first harmonic as the tangent
        u0 = coll.pack(np.tile(x_hopf, (coll.n_nodes, 1)), period, self.lam0)
        harmonic = np.real(q[None, :] * np.exp(2j * np.pi * coll.times[:, None]))
        v = coll.pack(harmonic, 0.0, 0.0)
        norm = np.sqrt(coll.inner(v, v))
        t0 = v / norm
        self._append_hopf(x_hopf, self.lam0, eigs, omega)
        ds0 = self.opts.amplitude0 * norm
        guess = u0 + ds0 * t0
        # the constant orbit has no phase to pin; the predicted one has
        u, core, _ = self._newton(guess, coll.nodes(guess), coll.weighted(t0),
                                  coll.inner(t0, u0) + ds0, newton=not self.opts.chord)
        first = self._point(u, core, t0)
        self._append(first, None)
        return first

    def start_at_orbit(self, t: Array, x: Array) -> _Point:
        if t.ndim != 1 or x.shape != (t.size, self.n) or t.size < 3 or not t[-1] > t[0]:
            raise ValueError(f"need increasing times and samples of shape ({t.size}, {self.n})")
        coll = self.coll
        s = (t - t[0]) / (t[-1] - t[0])
        nodes = np.column_stack([np.interp(coll.times, s, x[:, i]) for i in range(self.n)])
        u = coll.pack(nodes, t[-1] - t[0], self.lam0)
        for sweep in range(3 if self.opts.adapt_every else 1):
            if sweep:  # a mesh fitted to the orbit, which is then corrected on it
                u = self._remesh(_Point(u, np.zeros_like(u), np.zeros(0), np.zeros(0, bool))).u
            u, core, _ = self._newton(u, self.coll.nodes(u), self.e_lam, self.lam0, newton=True)
        point = self._point(u, core, self.opts.direction * self.e_lam)
        self._append(point, "EP")
        return point

    def start_at_checkpoint(self, cp: dict[str, Any]) -> _Point:
        """The last regular point of the branch as the run left it (see `_checkpoint`)."""
        mesh = np.asarray(cp["mesh"], float)
        if mesh.size != self.opts.ntst + 1:
            raise ValueError(f"the checkpoint's mesh has {mesh.size - 1} intervals, the options "
                             f"ask for ntst = {self.opts.ntst}")
        coll = self.coll = Collocation(self.n, self.opts.ntst, self.opts.ncol, mesh, self.scales)
        u, t = np.asarray(cp["u"], float), np.asarray(cp["tangent"], float)
        if u.shape != (coll.size,) or t.shape != (coll.size,):
            raise ValueError(f"the checkpoint's orbit has {u.size} unknowns, ncol = "
                             f"{self.opts.ncol} on {self.opts.ntst} intervals needs {coll.size}")
        last = self.branch.points[-1]
        last.label = cp["label"]  # UZ at a spent budget was only the end of that run
        # the linearisations the next step's chord matrix is made of, computed again: the
        # point's own (at u unless its mesh was adapted since) and the previous point's
        here = cp.get("linearised_at") or ({"mesh": cp["mesh"], "u": cp["u"]} if cp["chord"]
                                           else None)
        self.previous = self._linearise(cp.get("previous"))
        self.last_ds = float(cp.get("last_ds", 0.0))
        self.steps.ds, self.steps.rejected = float(cp["ds"]), int(cp["rejected_steps"])
        self.n_regular = int(cp["regular_points"])
        self.newton_iterations = int(cp["newton_iterations"])
        self.jacobian_updates = int(cp["jacobian_updates"])
        self.ext.nfev += int(cp["nfev"])
        self.ext.njev += int(cp["njev"])
        self.worst_trivial = float(cp["worst_trivial"])
        self.warnings = list(cp["warnings"])
        self.earlier_seconds = float(cp["seconds"])
        return _Point(u, t, last.multipliers, last.resolved, last.stable, self._linearise(here))

    def _linearise(self, record: Optional[dict[str, Any]]) -> Optional[_Linearisation]:
        """The linearisation at a checkpoint's record of an orbit and its mesh."""
        if record is None:
            return None
        mesh, u = np.asarray(record["mesh"], float), np.asarray(record["u"], float)
        coll = self.coll if np.array_equal(mesh, self.coll.mesh) else Collocation(
            self.n, self.coll.ntst, self.coll.ncol, mesh, self.scales)
        return _Linearisation(coll.assemble(self.ext, u), u)

    def _checkpoint(self, cur: _Point, clock: float) -> None:
        """Keep in the branch what `start_at_checkpoint` needs to go on from `cur` exactly
        as this run would (floats survive JSON exactly), and tell `on_point`. The arrays
        are kept as they are (none is changed once made): a document lists them when it is
        written, which a small FMU's family does not do at every point."""
        self.branch.checkpoint = {
            "mesh": self.coll.mesh, "u": cur.u, "tangent": cur.t,
            "chord": cur.lin is not None,
            "linearised_at": None if cur.lin is None or cur.lin.u is cur.u else _record(cur.lin),
            "previous": None if self.previous is None else _record(self.previous),
            "last_ds": self.last_ds, "ds": self.steps.ds, "label": self.branch.points[-1].label,
            "regular_points": self.n_regular, "rejected_steps": self.steps.rejected,
            "newton_iterations": self.newton_iterations, "jacobian_updates": self.jacobian_updates,
            "nfev": self.ext.nfev, "njev": self.ext.njev, "worst_trivial": self.worst_trivial,
            "warnings": list(self.warnings), "seconds": self._seconds(clock)}
        if self.on_point is not None:
            self.on_point(self.branch)

    # --- the end at a Hopf point -------------------------------------------------------
    def _through_equilibrium(self, a: Array, b: Array) -> bool:
        """From orbit a to orbit b the oscillation went through zero (b's points against
        a's) or all but vanished."""
        na, nb = self.coll.nodes(a), self.coll.nodes(b)
        ab = self.coll.deviation_inner(na, nb)
        return ab <= 0.0 or self.coll.deviation_inner(nb, nb) <= ZERO_AMPLITUDE ** 2 * \
            self.coll.deviation_inner(na, na)

    def _end_at_hopf(self, clock: float, a: Array, b: Array) -> CycleBranch:
        il = self.coll.ilam
        try:
            x, lam, eigs, omega = self._hopf_between(a, b)
        except (EvaluationError, StepFailure, np.linalg.LinAlgError, ValueError,
                RuntimeError) as exc:
            self.branch.points[-1].label = "MX"
            return self._finish(clock, False, f"the amplitude returned to zero between "
                                f"{self.branch.parameter} = {a[il]:.10g} and {b[il]:.10g}, "
                                f"but no Hopf point was located there: {exc}", "failure")
        self._append_hopf(x, lam, eigs, omega)
        return self._finish(clock, True, f"the amplitude returned to zero at the Hopf point "
                            f"{self.branch.parameter} = {lam:.10g}", "hopf")

    def _hopf_between(self, a: Array, b: Array) -> tuple[Array, float, Array, float]:
        """The Hopf point of the equilibria near orbit b (reached from orbit a): where the real
        part of the eigenvalue nearest 2 pi i / T changes sign (Brent in the parameter; the
        equilibrium by Newton at each value). The crossing lies beyond a and b (the parameter
        turns there); a secant through the real parts at a and b predicts it, and the bracket
        widens until it holds. Returns the equilibrium, the parameter, the eigenvalues there
        and omega."""
        coll, il = self.coll, self.coll.ilam
        target = 2j * np.pi / b[coll.iT]
        # per parameter value the equilibrium, its eigenvalues and the one nearest target,
        # kept: Brent evaluates the ends of its bracket again, which must keep their signs
        # however near zero (a warm start from elsewhere moves the equilibrium a little)
        found: dict[float, tuple[Array, Array, complex]] = {}
        guess = [coll.mean(coll.nodes(b))]

        def growth(lam: float) -> float:
            if lam not in found:
                x = guess[0] = self._equilibrium(guess[0], lam)
                eigs = np.linalg.eigvals(self.ext.jac_x(x, lam))
                found[lam] = (x, eigs, eigs[np.argmin(np.abs(eigs - target))])
            return float(found[lam][2].real)

        pb, pa = float(b[il]), float(a[il])
        if abs(pa - pb) <= 1e-9 * max(1.0, abs(pb)):
            pa = pb + 1e-6 * max(1.0, abs(pb))
        lam = pb
        gb = growth(pb)
        if gb != 0.0:
            ga = growth(pa)
            step = -gb * (pb - pa) / (gb - ga) if ga != gb else pa - pb
            for _ in range(40):
                if growth(pb + step) * gb <= 0.0:
                    scale = max(1.0, abs(pb))
                    lam = bracketed_root(growth, pb, pb + step, 1e-13 * scale, maxiter=100)
                    break
                step *= 2.0
            else:
                raise StepFailure(f"no sign change of the real part of the eigenvalue near "
                                  f"{target:.6g} beyond {self.branch.parameter} = {pb:.10g}")
        growth(lam)  # the equilibrium and eigenvalues at the root itself
        x, eigs, critical = found[lam]
        return x, lam, eigs, abs(float(critical.imag))

    def _equilibrium(self, x: Array, lam: float) -> Array:
        """Newton on f(x, lam) = 0 from x, steps measured in units of the scales."""
        opts = self.opts.steps
        for _ in range(opts.max_newton_iter):
            dx = np.linalg.solve(self.ext.jac_x(x, lam), -self.ext.f(x, lam))
            x = x + dx
            if np.all(np.abs(dx) <= opts.newton_tol * (self.scales + np.abs(x))):
                return x
        raise StepFailure(f"no equilibrium near the orbit at {self.branch.parameter} = {lam:.10g}")

    def _append_hopf(self, x: Array, lam: float, eigs: Array, omega: float) -> None:
        """The Hopf point as the orbit of amplitude 0 (HB), its multipliers exp(T lambda)."""
        period = 2.0 * np.pi / omega
        mult = np.exp(period * eigs)
        mult = mult[np.argsort(-np.abs(mult))]
        store = self.opts.store_profiles
        self.branch.points.append(CyclePoint(
            p=lam, period=period, amplitude=np.zeros(self.n), multipliers=mult,
            # at the Hopf point the critical pair gives two multipliers 1
            stable=bool(np.all(np.abs(mult[np.argsort(np.abs(mult - 1.0))[2:]]) < 1.0)),
            label="HB", times=self.coll.times.copy() if store else None,
            profile=np.tile(x, (self.coll.n_nodes, 1)) if store else None,
            maximum=np.array(x, float), minimum=np.array(x, float),
            resolved=np.ones(mult.size, dtype=bool)))
        self.branch.special.append(CycleSpecialPoint("HB", lam, period, np.zeros(self.n), 1.0 + 0j,
                                                     index=len(self.branch.points) - 1))
        self._report()

    # --- pieces ------------------------------------------------------------------------
    def _remesh(self, pt: _Point) -> _Point:
        """The point on a mesh adapted to its orbit (which the discretisation now uses); its
        linearisation stays on the old mesh, from which `_chord` carries it over."""
        old = self.coll
        new = Collocation(self.n, old.ntst, old.ncol, old.adapted_mesh(old.nodes(pt.u)),
                          self.scales)
        u = np.concatenate([old.interpolate_to(new, old.nodes(pt.u)).ravel(), pt.u[old.iT:]])
        t = np.concatenate([old.interpolate_to(new, old.nodes(pt.t)).ravel(), pt.t[old.iT:]])
        norm = np.sqrt(new.inner(t, t))
        self.coll = new
        return _Point(u, t / norm if norm > 0 else t, pt.multipliers, pt.resolved, pt.stable,
                      pt.lin)

    def _newton(self, guess: Array, ref: Array, border: Array, c: float,
                lu: Optional[CondensedLU] = None, newton: bool = False
                ) -> tuple[Array, Evaluation, int]:
        """Solve collocation, periodicity, int <x - ref, ref'> = 0 and border . u = c.

        The first iteration uses `lu` (the factorised matrix of the previous point, which
        has the same phase and border rows) or else the Jacobian at the guess. With
        `newton` every later iteration refreshes the Jacobian; without it the matrix is
        kept and its steps corrected by Broyden's updates while the residual decreases, and
        it is refreshed at the iterate where it does not. A Jacobian costs f_x at every
        collocation point (2n evaluations of f each for finite differences, one set of
        tangent passes for an FMU with directional derivatives), a chord iteration only f.
        Returns the solution, the last evaluation there (with the Jacobian only with
        `newton`) and the iterations. Steps and residuals are measured with the states in
        units of the scales."""
        coll, opts = self.coll, self.opts.steps
        phase = coll.phase_row(ref)
        phase_rhs = float(phase[: coll.iT] @ ref.ravel())
        u = np.array(guess, dtype=float)
        n_rows = coll.row_scale.size

        def residual(core: Evaluation) -> Array:
            return np.concatenate([core.residual, [phase @ u - phase_rhs, border @ u - c]])

        def size(r: Array) -> float:
            return max(float(np.linalg.norm(r[:n_rows] * coll.row_scale, np.inf)),
                       float(np.linalg.norm(r[n_rows:], np.inf)))

        core = coll.assemble(self.ext, u, jacobian=lu is None)
        if lu is None:
            lu = self._factor(core, phase, border)
        scale = coll.unknown_scale
        broyden = None if newton else Broyden(lu.solve, scale ** 2)
        r = residual(core)
        r0 = rprev = size(r)
        dprev = np.inf
        for it in range(1, opts.max_newton_iter + 1):
            du = lu.solve(-r) if broyden is None else broyden.step(r)
            if not np.all(np.isfinite(du)):
                raise StepFailure("singular corrector matrix")
            u = u + du
            core = coll.assemble(self.ext, u, jacobian=newton)
            r = residual(core)
            rnorm = size(r)
            dnorm = float(np.linalg.norm(du * scale, np.inf))
            step = dnorm <= opts.newton_tol * (1 + np.linalg.norm(u * scale, np.inf))
            # steps that stop shrinking while the residual stays within tolerance are driven
            # by the rounding noise of f (an FMU's inner solver): no iteration can do better
            at_noise_floor = rprev <= opts.residual_tol and dnorm > STAGNATION * dprev
            if rnorm <= opts.residual_tol and (step or at_noise_floor):
                self.newton_iterations += it
                return u, core, it
            if rnorm > DIVERGENCE * max(r0, opts.residual_tol):
                self.newton_iterations += it
                raise StepFailure(f"corrector diverged (residual {rnorm:.3g})")
            if newton:
                lu = self._factor(core, phase, border)
            elif rnorm > rprev:  # the updates do not help: a fresh matrix at this iterate
                broyden = Broyden(self._factor(coll.assemble(self.ext, u), phase, border).solve,
                                  scale ** 2)
            rprev, dprev = rnorm, dnorm
        self.newton_iterations += opts.max_newton_iter
        raise StepFailure(f"corrector not converged in {opts.max_newton_iter} iterations "
                          f"(residual {rnorm:.3g})")

    def _factor(self, core: Evaluation, phase: Array, border: Array) -> CondensedLU:
        self.jacobian_updates += 1
        return self.coll.factor(core, phase, border)

    def _point(self, u: Array, core: Evaluation, t_ref: Array) -> _Point:
        """Tangent (with the orbit itself as phase reference, as in the next step),
        multipliers and their resolution of the converged orbit u; `core` is the last
        evaluation there, linearised here unless it has the Jacobian."""
        coll = self.coll
        if core.blocks is None:
            core = coll.assemble(self.ext, u)
        phase = coll.phase_row(coll.nodes(u))
        condensed = CondensedCore(coll, core)
        rhs = np.zeros(coll.size)
        rhs[-1] = 1.0
        z = condensed.bordered(phase, coll.weighted(t_ref)).solve(rhs)  # <t_ref, z> = 1 > 0
        z = z / np.sqrt(coll.inner(z, z))
        mult = np.linalg.eigvals(condensed.monodromy())
        mult = mult[np.argsort(-np.abs(mult))]
        lam, spurious = unresolved_modes(coll, core.mean_jacobian, u[coll.iT],
                                         self.opts.resolution_tol)
        resolved = resolution(mult, spurious)
        stable = is_stable_cycle(mult[resolved]) and bool(np.all(lam.real < 0))
        return _Point(u, z, mult, resolved, stable, _Linearisation(core, u))

    def _correct(self, cur: _Point, ds: float) -> tuple[Array, Evaluation, int]:
        """The orbit at arclength ds from cur along its tangent (see `_newton`)."""
        coll = self.coll
        return self._newton(cur.u + ds * cur.t, coll.nodes(cur.u), coll.weighted(cur.t),
                            coll.inner(cur.t, cur.u) + ds, self._chord(cur, ds),
                            newton=not self.opts.chord)

    def _chord(self, cur: _Point, ds: float) -> Optional[CondensedLU]:
        """The chord matrix of the step of arclength ds from cur: the linearisations at the
        previous point and at cur extrapolated to the predicted orbit (off by O(ds^2), where
        cur's own is off by O(ds): on the gear the chord then needs 6 iterations instead of
        10 to 13), or without a previous point cur's own."""
        coll = self.coll
        if cur.lin is None:
            return None
        if self.previous is None:
            return self._own_chord(cur)
        theta = ds / self.last_ds
        here, before = self._at_points(cur.lin), self._at_points(self.previous)
        T = cur.u[coll.iT] + ds * cur.t[coll.iT]
        predicted = coll.linearisation(T, *(a + theta * (a - b) for a, b in zip(here, before)))
        return coll.factor(predicted, coll.phase_row(coll.nodes(cur.u)), coll.weighted(cur.t))

    def _own_chord(self, pt: _Point) -> CondensedLU:
        """[pt's linearisation; phase(pt); <pt's tangent, .>], factorised once."""
        if pt.lu is None:
            coll = self.coll
            core = pt.lin.core
            if not self._on_this_mesh(pt.lin):
                core = coll.linearisation(pt.u[coll.iT], *self._at_points(pt.lin))
            pt.lu = coll.factor(core, coll.phase_row(coll.nodes(pt.u)), coll.weighted(pt.t))
        return pt.lu

    def _at_points(self, lin: _Linearisation) -> tuple[Array, Array, Array]:
        """f, f_x and f_lam of a linearisation at the collocation points of the current mesh."""
        values = (lin.core.f, lin.core.f_x, lin.core.f_lam)
        if self._on_this_mesh(lin):
            return values
        return tuple(self.coll.carry(lin.core.coll, v) for v in values)

    def _on_this_mesh(self, lin: _Linearisation) -> bool:
        # by value, as a resumed run, whose meshes are new objects, must decide it too
        return np.array_equal(lin.core.coll.mesh, self.coll.mesh)

    def _secant_angle(self, cur: _Point, u: Array) -> float:
        """The angle between cur's tangent and the secant from cur to u."""
        d = u - cur.u
        norm = np.sqrt(self.coll.inner(d, d))
        if norm == 0.0:
            return 0.0
        return float(np.arccos(np.clip(self.coll.inner(cur.t, d) / norm, -1.0, 1.0)))

    def _on_bound(self, cur: _Point, new: _Point, bound: float) -> _Point:
        il = self.coll.ilam
        theta = (bound - cur.u[il]) / (new.u[il] - cur.u[il])
        u, core, _ = self._newton(cur.u + theta * (new.u - cur.u), self.coll.nodes(cur.u),
                                  self.e_lam, bound, newton=not self.opts.chord)
        u[il] = bound  # exact, not within the Newton tolerance
        return self._point(u, core, cur.t)

    # --- special points ----------------------------------------------------------------
    def _special_points(self, a: _Point, b: _Point, s_end: float) -> None:
        il = self.coll.ilam
        # test functions psi(point, s) of the events between a (s = 0) and b (s = s_end)
        events: list[tuple[str, Callable[[_Point, float], float]]] = []
        if (self.opts.detect_lpc and a.t[il] * b.t[il] < 0
                and min(abs(a.t[il]), abs(b.t[il])) > LPC_FLOOR):
            events.append(("LPC", lambda pt, s: float(pt.t[il])))
        mu_a, mu_b = _resolved(a), _resolved(b)
        if self.opts.detect_pd and pd_test(mu_a) * pd_test(mu_b) < 0:
            events.append(("PD", lambda pt, s: pd_test(_resolved(pt))))
        if self.opts.detect_ns and ns_count(mu_a) != ns_count(mu_b):
            pair = ns_pair(mu_a, mu_b)
            if pair is not None:
                events.append(("NS", _ns_test(*pair, s_end)))
            else:  # e.g. a pair that left the real axis outside the circle: no crossing
                self.warnings.append(f"non-real multipliers outside the unit circle changed "
                                     f"between {self.branch.parameter} = {a.u[il]:.10g} "
                                     f"and {b.u[il]:.10g} without a pair crossing it")
        found = []
        cache: dict[float, _Point] = {0.0: a, s_end: b}
        for label, psi in events:
            try:
                found.append(self._locate(label, psi, a, s_end, cache))
            except (EvaluationError, StepFailure, np.linalg.LinAlgError, ValueError,
                    RuntimeError) as exc:
                self.warnings.append(f"{label} between {self.branch.parameter} = "
                                     f"{a.u[il]:.10g} and {b.u[il]:.10g} not located: {exc}")
        for s, point, label in sorted(found, key=lambda item: item[0]):
            self._append(point, label, regular=False)
            record = self.branch.points[-1]
            self.branch.special.append(CycleSpecialPoint(
                label, record.p, record.period, record.amplitude,
                critical_multiplier(label, _resolved(point)), len(self.branch.points) - 1))

    def _locate(self, label: str, psi: Callable, a: _Point, s_end: float,
                cache: dict[float, _Point]) -> tuple[float, _Point, str]:
        coll = self.coll
        border = coll.weighted(a.t)
        c0 = float(border @ a.u)
        b = cache[s_end]

        def solve(s: float) -> _Point:
            if s not in cache:
                guess = a.u + (s / s_end) * (b.u - a.u)  # secant guess on the segment
                u, core, _ = self._newton(guess, coll.nodes(a.u), border, c0 + s,
                                          self._own_chord(a), newton=not self.opts.chord)
                cache[s] = self._point(u, core, a.t)
            return cache[s]

        s = bracketed_root(lambda s: psi(solve(s), s), 0.0, s_end,
                           self.opts.locate_tol * abs(s_end), maxiter=100)
        return s, solve(s), label

    def _append(self, pt: _Point, label: Optional[str], regular: bool = True) -> None:
        coll = self.coll
        nodes = coll.nodes(pt.u)
        hi, lo = coll.extrema(nodes)
        trivial, _ = split_trivial(_resolved(pt))
        error = abs(trivial - 1.0)
        self.worst_trivial = max(self.worst_trivial, error)
        store = self.opts.store_profiles
        self.branch.points.append(CyclePoint(
            p=float(pt.u[coll.ilam]), period=float(pt.u[coll.iT]), amplitude=0.5 * (hi - lo),
            multipliers=pt.multipliers, stable=pt.stable, label=label,
            times=coll.times.copy() if store else None, profile=nodes.copy() if store else None,
            trivial_multiplier_error=error, maximum=hi, minimum=lo, resolved=pt.resolved))
        if regular:
            self.n_regular += 1
        self._report()

    def _report(self) -> None:
        if self.progress is not None:
            self.progress(len(self.branch.points) - 1, self.branch.points[-1].p)

    def _seconds(self, clock: float) -> float:
        return self.earlier_seconds + time.perf_counter() - clock

    def _finish(self, clock: float, success: bool, message: str, end: str) -> CycleBranch:
        """The branch with its diagnostics; its checkpoint stays only where it can go on
        (a spent point budget)."""
        if self.worst_trivial > TRIVIAL_WARN:
            self.warnings.append(f"a trivial Floquet multiplier is {self.worst_trivial:.3g} "
                                 f"from 1: multipliers are unreliable, raise ntst")
        b = self.branch
        b.success, b.message = success, message
        if end != "budget":
            b.checkpoint = None
        b.diagnostics = {
            "nfev": self.ext.nfev, "njev": self.ext.njev,
            "newton_iterations": self.newton_iterations,
            "jacobian_updates": self.jacobian_updates,
            "rejected_steps": self.steps.rejected,
            "ntst": self.coll.ntst, "ncol": self.coll.ncol,
            "mesh": f"adapted every {self.opts.adapt_every} points" if self.opts.adapt_every
            else "uniform",
            "floquet": "eigenvalues of the monodromy condensed from the collocation blocks; "
                       "resolved: false where the collocation's stability function predicts "
                       "the multiplier of a mode the mesh does not resolve (stable then asks "
                       "that mode to decay; PD and NS leave it out)",
            "max_trivial_multiplier_error": self.worst_trivial,
            "end": end,
            "seconds": self._seconds(clock),
            "warnings": list(self.warnings),
        }
        return b


def _record(lin: _Linearisation) -> dict[str, list[float]]:
    """Where a linearisation was taken, for a checkpoint."""
    return {"mesh": lin.core.coll.mesh, "u": lin.u}


def _resolved(pt: _Point) -> Array:
    """The multipliers of pt that the mesh resolves."""
    return pt.multipliers[pt.resolved]


def _ns_test(mu_a: complex, mu_b: complex, s_end: float) -> Callable[[_Point, float], float]:
    def psi(pt: _Point, s: float) -> float:
        target = mu_a + (mu_b - mu_a) * s / s_end
        return float(abs(pt.multipliers[np.argmin(np.abs(pt.multipliers - target))]) - 1.0)
    return psi
