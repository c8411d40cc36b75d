"""Settling: an equilibrium to start a branch or a run from.

Newton's method on f(x, p) = 0 from the FMU's start values first: for most models (and for
a start where the equilibrium is unstable, which no simulation reaches) it converges in a
few steps. Only when it fails, the paper's loop 1: time-simulate from the start values with
the parameters imposed until every derivative, scaled by its state's nominal value, is
below `tol`, stopping early as soon as the response grows or stalls (an unstable or
undamped model would only drift further), then Newton from the best state seen (the one
with the smallest scaled derivatives). `newton_first=False` simulates first, as the
touchdown of the paper does, until it settles or t_max (a touchdown may rise before it
decays); `t_max = 0` is Newton alone. The result records which happened.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .errors import SettleError
from .fmi.system import FmuSystem
from .timedomain import IntegratorOptions, integrate, within_range

Array = np.ndarray


@dataclass(frozen=True)
class SettleOptions:
    """Settings of `settle`.

    tol: settled when max_i |f_i| / nominal_i < tol (1/s); loose, Newton does the rest.
    t_max: longest simulated time (0: no simulation, Newton alone).
    newton_first: try Newton from the start values before any simulation.
    growth, stall_steps: a simulation after a failed Newton stops when the scaled
        derivatives exceed `growth` times their smallest value so far, or when two windows
        of `stall_steps` integrator steps span the same range of them (within 1 %); a
        touchdown asked for (newton_first=False) runs until it settles or t_max.
    newton_tol: Newton stops when max_i |f_i| / nominal_i < newton_tol ...
    newton_step_tol: ... or when its step is below newton_step_tol * nominal for every state.
    require_settled: raise instead of polishing when the simulation does not settle.
    """

    tol: float = 1e-3
    t_max: float = 100.0
    newton_first: bool = True
    growth: float = 100.0
    stall_steps: int = 500
    newton_tol: float = 1e-9
    newton_step_tol: float = 1e-10
    max_newton: int = 30
    require_settled: bool = False
    integrator: IntegratorOptions = IntegratorOptions()

    def __post_init__(self) -> None:
        if not self.t_max >= 0:
            raise ValueError(f"t_max must be >= 0 s, got {self.t_max}")
        if not self.tol > 0:
            raise ValueError(f"tol must be > 0, got {self.tol}")
        if not self.growth > 1 or self.stall_steps < 1:
            raise ValueError("need growth > 1 and stall_steps >= 1")


@dataclass
class SettleResult:
    """An equilibrium and how it was found."""

    x: Array
    p: Array
    state_names: list[str]
    parameter_names: list[str]
    residual: float  # max_i |f_i(x, p)| / nominal_i
    success: bool
    message: str
    settled: bool  # the time simulation met `tol` (or was not needed)
    t_settle: float  # simulated time used
    newton_iterations: int
    seconds: float
    calls: dict[str, int] = field(default_factory=dict)


def scaled_residual(system: FmuSystem, r: Array) -> float:
    return float(np.max(np.abs(r) / system.nominals)) if r.size else 0.0


def iterations(k: int) -> str:
    return f"{k} Newton iteration{'' if k == 1 else 's'}"


@dataclass
class NewtonResult:
    x: Array
    residual: float
    iterations: int
    success: bool
    message: str


def newton(system: FmuSystem, x0: Array, p: Array, tol: float = 1e-9, max_iter: int = 30,
           step_tol: float = 1e-10) -> NewtonResult:
    """Solve f(x, p) = 0 from x0: Newton steps with jac_x, halved while the residual grows,
    each trial point clipped to the states' declared ranges (`within_range`).

    Converged when the scaled residual is below `tol`, or when the full Newton step is below
    `step_tol` times every state's nominal: an FMU that solves constraints iteratively inside
    has a residual floor set by its own tolerance, and there a Newton step changes nothing."""
    p = np.asarray(p, dtype=float)
    x = within_range(system, np.array(x0, dtype=float))  # a simulation's end may be just past
    r = system.f(x, p)
    res = scaled_residual(system, r)
    for k in range(max_iter + 1):
        if res < tol:
            if k < max_iter:  # one step more, kept if it helps: quadratic convergence from here
                x, r, res, k = _polish(system, x, p, r, res, k)
            return NewtonResult(x, res, k, True, f"converged in {iterations(k)}")
        if k == max_iter:
            break
        try:
            step = np.linalg.solve(system.jac_x(x, p), -r)
        except np.linalg.LinAlgError:
            return NewtonResult(x, res, k, False, "singular Jacobian (a fold, or a pinned "
                                "state that leaves the equilibrium undetermined?)")
        if np.max(np.abs(step) / system.nominals, initial=0.0) < step_tol:
            return NewtonResult(x, res, k, True, f"converged in {iterations(k)} (step below "
                                f"{step_tol:g} of the nominals at residual {res:.3g})")
        scale = 1.0
        while scale > 2 ** -10:
            trial = within_range(system, x + scale * step)
            r_trial = system.f(trial, p)
            res_trial = scaled_residual(system, r_trial)
            # max-norm on scaled residuals; accept any decrease
            if res_trial < res:
                x, r, res = trial, r_trial, res_trial
                break
            scale /= 2
        else:
            return NewtonResult(x, res, k, False, f"no decrease of the residual {res:.3g} "
                                "along the Newton step")
    return NewtonResult(x, res, max_iter, False, f"no convergence in {max_iter} Newton iterations "
                        f"(residual {res:.3g})")


def _polish(system: FmuSystem, x: Array, p: Array, r: Array, res: float, k: int
            ) -> tuple[Array, Array, float, int]:
    """A last Newton step from a converged x, kept only if it lowers the residual (an FMU's
    residual floor may not let it)."""
    try:
        trial = within_range(system, x + np.linalg.solve(system.jac_x(x, p), -r))
    except np.linalg.LinAlgError:
        return x, r, res, k
    r_trial = system.f(trial, p)
    res_trial = scaled_residual(system, r_trial)
    return (trial, r_trial, res_trial, k + 1) if res_trial < res else (x, r, res, k)


@dataclass
class _Watch:
    """Follows a settling simulation: the best state seen, and whether to stop. With
    `early`, it stops as soon as the response grows (`growth` times the smallest scaled
    derivatives so far) or stalls (two windows of `stall_steps` steps whose smallest and
    largest scaled derivatives agree within 1 %: an oscillation neither decaying nor
    growing); a touchdown that rises before it decays has windows that differ."""

    system: FmuSystem
    p: Array
    options: SettleOptions
    early: bool
    best: float = np.inf
    x_best: Optional[Array] = None
    window: list[float] = field(default_factory=list)
    last_window: Optional[tuple[float, float]] = None
    reason: str = ""

    def __call__(self, t: float, x: Array) -> bool:
        res = scaled_residual(self.system, self.system.f(x, self.p))
        if res < self.best:
            self.best, self.x_best = res, np.array(x, dtype=float)
        if res < self.options.tol:
            self.reason = f"settled at t = {t:.4g} s"
        elif self.early:
            self._judge(t, res)
        return bool(self.reason)

    def _judge(self, t: float, res: float) -> None:
        if res > self.options.growth * self.best:
            self.reason = (f"stopped at t = {t:.4g} s: the response grows (scaled derivatives "
                           f"{res:.3g}, {self.options.growth:g} times their smallest {self.best:.3g})")
            return
        self.window.append(res)
        if len(self.window) < self.options.stall_steps:
            return
        now, self.window = (min(self.window), max(self.window)), []
        before, self.last_window = self.last_window, now
        if before is not None and all(abs(a - b) <= 0.01 * b for a, b in zip(now, before)):
            self.reason = (f"stopped at t = {t:.4g} s: the response stalls (scaled derivatives "
                           f"between {now[0]:.3g} and {now[1]:.3g} over two windows of "
                           f"{self.options.stall_steps} steps)")


def settle(
    system: FmuSystem,
    p: Array,
    options: SettleOptions = SettleOptions(),
    x0: Optional[Array] = None,
    progress: bool = False,
) -> SettleResult:
    """Equilibrium of `system` at parameters p, from the FMU's start values (or x0).

    Raises SettleError (with `.result`) when no equilibrium is found.
    """
    start = time.perf_counter()
    counters = system.counters.copy()
    p = np.asarray(p, dtype=float)
    x_start = system.start_state(p) if x0 is None else np.asarray(x0, dtype=float)

    def result(x, residual, success, message, iterations, done=True, t=0.0):
        return SettleResult(x=x, p=p, state_names=list(system.state_names),
                            parameter_names=list(system.parameter_names), residual=residual,
                            success=success, message=message, settled=done, t_settle=t,
                            newton_iterations=iterations, seconds=time.perf_counter() - start,
                            calls=system.counters.since(counters))

    tried = ""
    if options.newton_first or options.t_max == 0:
        first = newton(system, x_start, p, options.newton_tol, options.max_newton,
                       options.newton_step_tol)
        message = f"Newton from the start values: {first.message}"
        if first.success:
            return result(first.x, first.residual, True, message, first.iterations)
        if options.t_max == 0:
            raise SettleError(system.model.path, f"no equilibrium found: {message} (no time "
                              "simulation: t_max = 0)",
                              result(first.x, first.residual, False, message, first.iterations))
        tried = f"{message}; then the simulation "
    watch = _Watch(system, p, options, early=bool(tried))
    if watch(0.0, x_start):
        t_reached, x_sim, done = 0.0, x_start, True
    else:
        run = integrate(system, x_start, p, options.t_max, options.integrator, stop=watch,
                        progress=progress, description="settle", record=False)
        t_reached = float(run.t[-1])
        done = run.status == 1 and watch.best < options.tol
        x_sim = watch.x_best if watch.x_best is not None else run.x[:, -1]
        if not watch.reason:
            watch.reason = f"did not settle by t = {t_reached:.4g} s ({run.message})"
    sim_message = f"{tried}{watch.reason}"
    if not done and options.require_settled:
        res = scaled_residual(system, system.f(x_sim, p))
        raise SettleError(system.model.path, sim_message,
                          result(x_sim, res, False, sim_message, 0, done, t_reached))
    polish = newton(system, x_sim, p, options.newton_tol, options.max_newton,
                    options.newton_step_tol)
    where = "" if done else " from the best state seen"
    message = f"{sim_message}; Newton{where}: {polish.message}"
    out = result(polish.x, polish.residual, polish.success, message, polish.iterations, done,
                 t_reached)
    if not polish.success:
        raise SettleError(system.model.path, f"no equilibrium found: {message}", out)
    return out
