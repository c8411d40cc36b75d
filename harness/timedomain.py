"""Time-domain checks: simulate x' = f(x, p) with a stiff integrator, classify stability.

The integrator is scipy's BDF or Radau on the system's right-hand side, with its Jacobian
(`jac_x`, exact for FMUs with directional derivatives), stepped one step at a time so
that the FMU hears of every accepted step (fmi2CompletedIntegratorStep, when it needs it)
and long runs show progress. `classify` perturbs an equilibrium, simulates and fits the
growth or decay rate of the envelope of one output's oscillation.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Callable, Literal, Optional

import numpy as np
from scipy.integrate import BDF, Radau
from scipy.signal import find_peaks
from tqdm import tqdm

from .system import FmuSystem

Array = np.ndarray


@dataclass(frozen=True)
class IntegratorOptions:
    """Stiff integrator settings; absolute tolerances scale with the states' nominal values."""

    method: Literal["BDF", "Radau"] = "BDF"
    rtol: float = 1e-6
    atol: float = 1e-8  # times each state's nominal
    max_step: float = np.inf
    max_steps: int = 200_000


@dataclass
class SimulationResult:
    """Like scipy's solve_ivp result: the trajectory and its diagnostics."""

    t: Array
    x: Array  # (n, len(t))
    status: int  # as solve_ivp: 0 reached t_end, 1 stopped by `stop`, -1 failed
    success: bool
    message: str
    nsteps: int
    events: int  # events the FMU asked for at completed steps
    seconds: float
    calls: dict[str, int]


def _nominals(system) -> Array:
    return np.asarray(getattr(system, "nominals", np.ones(system.n)), dtype=float)


def integrate(
    system: FmuSystem,
    x0: Array,
    p: Array,
    t_end: float,
    options: IntegratorOptions = IntegratorOptions(),
    t_eval: Optional[Array] = None,
    stop: Optional[Callable[[float, Array], bool]] = None,
    progress: bool = False,
    description: str = "simulate",
    record: bool = True,
) -> SimulationResult:
    """Integrate from t = 0 to t_end (or until `stop(t, x)` is true after a step).

    Records every step, or the points of `t_eval` (from the dense output), or with
    `record=False` only the last step (long settling runs of large models). The FMU's own
    time stays at its start time: the model is taken to be autonomous, as equilibria need.
    """
    model = getattr(system, "model", None)
    if model is not None and model.model_description.numberOfEventIndicators:
        warnings.warn(f"{model.path}: the FMU has {model.model_description.numberOfEventIndicators} "
                      "event indicators; this integrator does not locate state events", stacklevel=3)
    start = time.perf_counter()
    counters = system.counters.copy() if hasattr(system, "counters") else None
    p = np.asarray(p, dtype=float)
    x = np.array(x0, dtype=float)
    atol = options.atol * _nominals(system)
    jac = (lambda t, y: system.jac_x(y, p)) if callable(getattr(system, "jac_x", None)) else None
    solver_class = {"BDF": BDF, "Radau": Radau}[options.method]

    def new_solver(t0: float, y0: Array):
        return solver_class(lambda t, y: system.f(y, p), t0, y0, t_end, jac=jac, rtol=options.rtol,
                            atol=atol, max_step=options.max_step)

    solver = new_solver(0.0, x)
    ts, xs = ([], []) if t_eval is not None else ([0.0], [x.copy()])
    pending = list(np.asarray(t_eval, float)) if t_eval is not None else []
    nsteps = events = 0
    status, message = 0, "reached t_end"
    bar = tqdm(total=float(t_end), disable=not progress, desc=description, unit="s",
               bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} s [{elapsed}<{remaining}]")
    with bar:
        while pending and pending[0] <= 0.0:
            ts.append(pending.pop(0))
            xs.append(x.copy())
        while solver.status == "running":
            if nsteps >= options.max_steps:
                status, message = -1, f"stopped after max_steps = {options.max_steps}"
                break
            t_old = solver.t
            error = solver.step()
            nsteps += 1
            if solver.status == "failed":
                status, message = -1, f"integrator failed at t = {solver.t:.6g}: {error}"
                break
            if pending and pending[0] <= solver.t:
                dense = solver.dense_output()
                while pending and pending[0] <= solver.t:
                    ts.append(pending.pop(0))
                    xs.append(dense(ts[-1]))
            elif t_eval is None:
                if not record:
                    ts.clear()
                    xs.clear()
                ts.append(solver.t)
                xs.append(solver.y.copy())
            bar.update(solver.t - t_old)
            if hasattr(system, "step_completed") and system.step_completed(solver.y, p):
                events += 1
                solver = new_solver(solver.t, system.current_state())
            if stop is not None and stop(solver.t, solver.y):
                status, message = 1, f"stopped at t = {solver.t:.6g}"
                break
    x_out = np.array(xs).T if xs else np.zeros((system.n, 0))
    calls = system.counters.since(counters) if counters is not None else {}
    return SimulationResult(t=np.array(ts), x=x_out, status=status, success=status >= 0,
                            message=message, nsteps=nsteps, events=events,
                            seconds=time.perf_counter() - start, calls=calls)


def simulate(
    system: FmuSystem,
    x0: Array,
    p: Array,
    t_end: float,
    t_eval: Optional[Array] = None,
    options: IntegratorOptions = IntegratorOptions(),
    progress: bool = False,
) -> SimulationResult:
    """Simulate x' = f(x, p) from x0 over [0, t_end] with a stiff integrator."""
    return integrate(system, x0, p, t_end, options, t_eval=t_eval, progress=progress)


@dataclass(frozen=True)
class ClassifyOptions:
    """Settings of `classify`.

    amplitude: perturbation of every state, relative to its nominal value.
    rate_tol: |growth rate| (1/s) at or below which the verdict is 'm' (marginal).
    discard: fraction of the run ignored by the fit, so that faster, decaying modes have
        died out and the envelope is that of the least damped one.
    """

    t_end: float = 5.0
    amplitude: float = 1e-3
    rate_tol: float = 0.05
    samples: int = 4000
    discard: float = 0.2
    integrator: IntegratorOptions = IntegratorOptions()


@dataclass
class ClassifyResult:
    """Verdict 's' (decays), 'u' (grows), 'm' (rate within rate_tol of zero), and the fit."""

    verdict: str
    rate: float  # fitted growth rate of the envelope, 1/s
    success: bool
    message: str
    output: str
    t: Array
    y: Array  # the output along the run
    peak_t: Array = field(repr=False, default_factory=lambda: np.zeros(0))
    peak_y: Array = field(repr=False, default_factory=lambda: np.zeros(0))
    seconds: float = 0.0
    calls: dict[str, int] = field(default_factory=dict)


def envelope_rate(t: Array, d: Array, discard: float = 0.2) -> tuple[float, Array, Array]:
    """Growth rate of |d|'s envelope: a line through log of its peaks (or of |d| itself
    when it does not oscillate) over the part of the run after `discard`."""
    d = np.abs(np.asarray(d, float))
    keep = t >= t[0] + discard * (t[-1] - t[0])
    t, d = t[keep], d[keep]
    peaks, _ = find_peaks(d)
    if peaks.size >= 3:
        tp, dp = t[peaks], d[peaks]
    else:
        tp, dp = t, d
    ok = dp > 0
    if ok.sum() < 2:
        return 0.0, tp, dp  # no motion at all: neither growth nor decay
    slope = np.polyfit(tp[ok], np.log(dp[ok]), 1)[0]
    return float(slope), tp, dp


def classify(
    system: FmuSystem,
    x_eq: Array,
    p: Array,
    output: Optional[str] = None,
    perturbation: Optional[Array] = None,
    options: ClassifyOptions = ClassifyOptions(),
    progress: bool = False,
) -> ClassifyResult:
    """Perturb the equilibrium x_eq, simulate, and classify it from the envelope of `output`.

    `output` is a state name or any variable of the FMU (default: the first state);
    `perturbation` defaults to amplitude * nominal in every state.
    """
    start = time.perf_counter()
    x_eq = np.asarray(x_eq, dtype=float)
    nominals = _nominals(system)
    dx = options.amplitude * nominals if perturbation is None else np.asarray(perturbation, float)
    name = output or system.state_names[0]
    t_eval = np.linspace(0.0, options.t_end, options.samples)
    run = integrate(system, x_eq + dx, p, options.t_end, options.integrator, t_eval=t_eval,
                    progress=progress, description=f"classify {name}")
    y = read_output(system, run.x, p, name)
    y_eq = read_output(system, x_eq[:, None], p, name)[0]
    message = run.message if run.success else f"integration incomplete ({run.message})"
    return judge(name, run.t, y, y_eq, options, run.success, message, start, run.calls)


def judge(name: str, t: Array, y: Array, y_eq: float, options: ClassifyOptions, success: bool,
          message: str, start: float, calls: dict[str, int]) -> ClassifyResult:
    """The verdict on a run of `name` (y at times t) about its equilibrium value y_eq, by
    whichever interface it was integrated; `start` is the perf_counter time the run began."""
    if t.size < 10:
        return ClassifyResult("u", np.inf, False, f"run ended too early to fit: {message}",
                              name, t, y, seconds=time.perf_counter() - start, calls=calls)
    rate, tp, dp = envelope_rate(t, y - y_eq, options.discard)
    verdict = "m" if abs(rate) <= options.rate_tol else ("u" if rate > 0 else "s")
    return ClassifyResult(verdict, rate, success, message, name, t, y, tp, dp,
                          time.perf_counter() - start, calls)


def read_output(system: FmuSystem, x: Array, p: Array, name: str) -> Array:
    """`name` (a state or any variable of the FMU) at each column of x."""
    if name in system.state_names:
        return x[list(system.state_names).index(name)]
    return np.array([system.outputs(x[:, j], p, [name])[0] for j in range(x.shape[1])])
