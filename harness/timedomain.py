"""Time-domain checks: simulate x' = f(x, p) with a stiff integrator, classify stability.

The integrator is scipy's BDF or Radau on the system's right-hand side, with its Jacobian
(`jac_x`, exact for FMUs with directional derivatives), stepped one step at a time so
that the FMU hears of every accepted step (fmi2CompletedIntegratorStep, when it needs it)
and long runs show progress. `classify` perturbs an equilibrium, simulates and fits the
growth or decay rate of the envelope of one output's oscillation.

A fixed window (`ClassifyOptions.t_end`) may be too short for a slow mode to show its growth
or decay; with t_end = AUTO the window comes from the linearisation at the equilibrium
(`plan_window`: several periods of the slowest oscillation near the imaginary axis that the
output sees, and a few e-folds of the leading mode's growth or decay), and the run is then
continued until its rate is decided or a cap is reached (`run_until_decided`), where a run
still undecided is marginal.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable, Literal, Optional

import numpy as np

from .fmi.system import FmuSystem
from .progress import progress_bar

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


def within_range(system, x: Array) -> Array:
    """x with each state clipped to its declared range (`state_bounds`): an FMU may refuse a
    state beyond it, and an equilibrium on the bound (a population at 0) is reached there."""
    lower, upper = getattr(system, "state_bounds", (-np.inf, np.inf))
    return np.clip(x, lower, upper)


def _declares_ranges(system) -> bool:
    lower, upper = getattr(system, "state_bounds", (-np.inf, np.inf))
    return bool(np.isfinite(lower).any() or np.isfinite(upper).any())


def default_perturbation(system, x_eq: Array, amplitude: float) -> Array:
    """amplitude * nominal in every state, the other way for a state it would take out of its
    declared range (`state_bounds`; an FMU may refuse it there, as a population below 0)."""
    dx = amplitude * _nominals(system)
    lower, upper = getattr(system, "state_bounds", (-np.inf, np.inf))
    moved = np.asarray(x_eq, dtype=float) + dx
    return np.where((moved < lower) | (moved > upper), -dx, dx)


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
    # A state decaying onto a bound of its declared range (a population to 0) is stepped past
    # it by the integrator's error, where an FMU may refuse it: f and f_x are taken at the
    # state clipped to the range (the same inside it).
    at = (lambda y: within_range(system, y)) if _declares_ranges(system) else (lambda y: y)
    jac = ((lambda t, y: system.jac_x(at(y), p)) if callable(getattr(system, "jac_x", None))
           else None)
    import scipy.integrate  # here, not at start-up: commands that never integrate skip it (~0.7 s)

    solver_class = {"BDF": scipy.integrate.BDF, "Radau": scipy.integrate.Radau}[options.method]

    def new_solver(t0: float, y0: Array):
        return solver_class(lambda t, y: system.f(at(y), p), t0, y0, t_end, jac=jac,
                            rtol=options.rtol, atol=atol, max_step=options.max_step)

    solver = new_solver(0.0, x)
    ts, xs = ([], []) if t_eval is not None else ([0.0], [x.copy()])
    pending = list(np.asarray(t_eval, float)) if t_eval is not None else []
    nsteps = events = 0
    status, message = 0, "reached t_end"
    bar = progress_bar(progress, total=float(t_end), desc=description, unit="s",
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


AUTO = math.inf  # t_end: no fixed window; chosen from the linearisation, run until decided

TWO_PI = 2.0 * math.pi
SEEN = 1e-3  # the output sees a mode whose amplitude in it is this fraction of the largest's
NEAR = 0.5  # near the axis: decays at most 1 + NEAR times as fast as the leading mode
SETTLED = 0.1  # a mode further left has died out once it is this fraction of the leading one
PER_PERIOD = 40  # samples per period of the fastest mode near the axis: peaks 0.3 % off at most
LEAST_PEAKS = 3.5  # half-periods of the leading oscillation after the discard: three peaks to fit
# A decaying run ends this many decades above the integrators' absolute tolerance: measured on
# a -0.25 1/s mode from a 1e-4 perturbation (atol 1e-8), the fitted rate is 1.5 % too steep
# when the envelope ends 1.8 decades above it, 4 % at 1 decade (larger steps, more damping).
FLOOR_MARGIN = 2.0


@dataclass(frozen=True)
class WindowOptions:
    """The automatic window of a run (t_end = AUTO) and when its verdict is decided.

    periods: the window holds this many periods of the slowest oscillatory mode near the
        imaginary axis that the output sees ...
    e_folds: ... and this many e-folds of the leading mode's growth or decay over the fitted
        part of the run (after the modes further left have died out), so that it rises well
        above the fit's noise.
    sigmas, min_change: the fitted rate is decided when it is `sigmas` standard errors from
        zero and the envelope changed by `min_change` (log) over the fitted stretch; an
        undecided run is continued, twice as long each time, ...
    t_max: ... up to this window. A run undecided there is 'm' (marginal): a neutral mode is
        not decided by waiting, and rates below about min_change / t_max are called so.
    """

    periods: float = 5.0
    e_folds: float = 3.0
    sigmas: float = 4.0
    min_change: float = 1.0
    t_max: float = 600.0

    def __post_init__(self) -> None:
        for name in ("periods", "e_folds", "sigmas", "min_change", "t_max"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")


@dataclass(frozen=True)
class ClassifyOptions:
    """Settings of `classify`.

    t_end: simulated time after the perturbation (s), or AUTO (see `WindowOptions`).
    amplitude: perturbation of every state, relative to its nominal value.
    rate_tol: with a fixed t_end, |growth rate| (1/s) at or below which the verdict is 'm'
        (marginal); an automatic window calls 'm' what it cannot decide by window.t_max.
    samples: output samples over the (planned) window.
    discard: with a fixed t_end, the fraction of the run ignored by the fit, so that faster,
        decaying modes have died out and the envelope is that of the least damped one (an
        automatic window ignores the time the linearisation says they need).
    decades: an automatic window's rate is fitted while the envelope stays within this many
        decades of its start (`fit_envelope`).
    """

    t_end: float = 5.0
    amplitude: float = 1e-3
    rate_tol: float = 0.05
    samples: int = 4000
    discard: float = 0.2
    integrator: IntegratorOptions = IntegratorOptions()
    decades: float = 3.0
    window: WindowOptions = WindowOptions()


@dataclass(frozen=True)
class Window:
    """A run's planned window: its length (s), why ("periods", "growth", "linear", "peaks",
    "cap"; see `plan_window`), the sampling interval (s), the leading eigenvalue the output
    sees, and the start of the run the fit ignores (s) while the modes further left die out."""

    seconds: float
    reason: str
    dt: float
    leading: complex
    discard: float

    def fraction(self, t_end: float) -> float:
        """The discarded start as a fraction of a run t_end long (as `envelope_rate` takes it)."""
        return min(self.discard / t_end, 1.0)


@dataclass(frozen=True)
class RateFit:
    """A line through log(envelope): the rate (1/s), its standard error (from the points
    less two degrees of freedom) and the envelope's log change over the fitted stretch."""

    rate: float
    error: float
    change: float


@dataclass(frozen=True)
class Decision:
    """The rate of a run continued until decided: `fit` is None when the envelope left the
    fit's band within three peaks (then `rate` is the whole run's fit), `t_end` the window
    it ran for, `extensions` how often it was continued, `capped` whether it reached t_max."""

    rate: float
    fit: Optional[RateFit]
    t_end: float
    decided: bool
    extensions: int
    capped: bool

    @property
    def verdict(self) -> str:
        if not self.decided or self.rate == 0:
            return "m"
        return "u" if self.rate > 0 else "s"

    def reason(self, planned: str) -> str:
        """Why the window is as long as it is, given the planned window's reason."""
        return "cap" if self.capped else ("extended" if self.extensions else planned)


@dataclass
class ClassifyResult:
    """Verdict 's' (decays), 'u' (grows), 'm' (rate within rate_tol of zero, or undecided by
    an automatic window's cap), and the fit; `window` and `decision` for an automatic window."""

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
    window: Optional[Window] = None
    decision: Optional[Decision] = None


def envelope_rate(t: Array, d: Array, discard: float = 0.2) -> tuple[float, Array, Array]:
    """Growth rate of |d|'s envelope: a line through log of its peaks (or of |d| itself
    when it does not oscillate) over the part of the run after `discard`."""
    d = np.abs(np.asarray(d, float))
    keep = t >= t[0] + discard * (t[-1] - t[0])
    t, d = t[keep], d[keep]
    from scipy.signal import find_peaks  # here: ~0.7 s to import, only runs that fit need it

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


def fit_envelope(peak_t: Array, peak_y: Array, decades: float) -> Optional[RateFit]:
    """The envelope's rate over the stretch where its peaks stay within `decades` of the first
    one: beyond it a decaying run sinks into the integrator's noise floor and a growing one
    saturates on the limit cycle, and neither is the linear rate. None when fewer than three
    peaks are left (no oscillation to fit)."""
    if peak_y.size < 3 or peak_y[0] <= 0:
        return None
    ratio = np.abs(np.log10(np.maximum(peak_y, 1e-300) / peak_y[0]))
    outside = np.flatnonzero(ratio > decades)
    end = int(outside[0]) if outside.size else peak_y.size
    if end < 3:
        return None
    t, log_y = peak_t[:end], np.log(peak_y[:end])
    slope, intercept = np.polyfit(t, log_y, 1)
    # from three points on: a well damped mode shows only a few peaks above the noise floor,
    # and a longer run would only add noise
    residual = log_y - (slope * t + intercept)
    error = math.sqrt(float(residual @ residual) / (end - 2) / float(np.sum((t - t.mean()) ** 2)))
    return RateFit(float(slope), error, abs(float(slope)) * float(t[-1] - t[0]))


def judge_rate(t: Array, d: Array, discard: float, decades: float,
               options: WindowOptions) -> tuple[float, Optional[RateFit], bool]:
    """The rate of a run (d: the output minus its equilibrium value at times t; the fraction
    `discard` of it ignored), its fit, and whether it is decided. An envelope that leaves the
    band within three peaks grows or decays unmistakably (its rate is then the whole run's
    fit); so is one that does not move at all (rate 0, marginal)."""
    rate, tp, dp = envelope_rate(t, d, discard)
    fit = fit_envelope(tp, dp, decades)
    if fit is None:
        return rate, None, True
    decided = abs(fit.rate) > options.sigmas * fit.error and fit.change >= options.min_change
    return fit.rate, fit, decided


Judge = Callable[[Array, Array], tuple[float, Optional[RateFit], bool]]


def run_until_decided(advance: Callable[[float], tuple[Array, Array, bool]], judge: Judge,
                      t_start: float, t_max: float) -> Decision:
    """Run to t_start, then on (twice as long each time, up to t_max) until the rate is
    decided. advance(t_end) continues the same run to t_end and returns the times, the output
    minus its equilibrium value, and whether the run can go on (its integration succeeded);
    judge(t, d) is the rate, fit and decision on them (`judge_rate`)."""
    t_end, extensions = min(t_start, t_max), 0
    while True:
        t, d, ok = advance(t_end)
        capped = t_end >= t_max
        if t.size < 10:  # as `judge`: nothing to fit, a run that ended at once is not stable
            return Decision(math.inf, None, t_end, True, extensions, capped)
        rate, fit, decided = judge(t, d)
        if decided or capped or not ok:
            return Decision(rate, fit, t_end, decided, extensions, capped)
        t_end, extensions = min(2.0 * t_end, t_max), extensions + 1


def output_row(system: FmuSystem, x_eq: Array, p: Array, name: str) -> Array:
    """d(name)/dx at x_eq: a unit row for a state, else central differences of the variable."""
    names = list(system.state_names)
    if name in names:
        return np.eye(system.n)[names.index(name)]
    h = 1e-6 * np.maximum(np.abs(x_eq), _nominals(system))
    row = np.empty(system.n)
    for j in range(system.n):
        e = np.zeros(system.n)
        e[j] = h[j]
        up, down = (system.outputs(x_eq + s * e, p, [name])[0] for s in (1.0, -1.0))
        row[j] = (up - down) / (2.0 * h[j])
    return row


def linear_modes(system: FmuSystem, x_eq: Array, p: Array, name: str, dx: Array) -> tuple[Array, Array]:
    """The eigenvalues of the Jacobian at x_eq, and each mode's amplitude in the output `name`
    after the perturbation dx (the mode's share of dx, seen through the output)."""
    eigenvalues, vectors = np.linalg.eig(system.jac_x(x_eq, p))
    share = np.linalg.lstsq(vectors, np.asarray(dx, dtype=complex), rcond=None)[0]
    return eigenvalues, np.abs((output_row(system, x_eq, p, name) @ vectors) * share)


def plan_window(eigenvalues: Array, amplitudes: Array, options: ClassifyOptions) -> Window:
    """The window of a run whose output sees the modes `eigenvalues` with `amplitudes`.

    The leading mode is the rightmost one the output sees. The fit ignores the start of the
    run until the modes further left that start larger have fallen to SETTLED of it; after
    that, the window holds the longer of
    periods: options.window.periods periods of the slowest oscillation near the axis (its
        real part within NEAR * |Re lambda| of the leading one's; of the slowest rate the cap
        resolves, e_folds / t_max, for a neutral leading mode), and
    growth: e_folds of the leading mode's growth or decay,
    but only while its envelope stays linear ("linear": it grows by at most `decades`, or
    decays to FLOOR_MARGIN decades above the integrators' absolute tolerance), and at least
    LEAST_PEAKS half-periods of the leading oscillation ("peaks": a well damped mode shows
    few peaks before the noise); capped at window.t_max ("cap"; also where the leading mode
    is neutral). The sampling interval resolves the fastest oscillation near the axis with
    PER_PERIOD samples."""
    lam = np.asarray(eigenvalues, dtype=complex)
    amp = np.asarray(amplitudes, dtype=float)
    seen = amp >= SEEN * amp.max() if amp.max() > 0 else np.ones(lam.size, dtype=bool)
    k = int(np.flatnonzero(seen)[np.argmax(lam[seen].real)])
    lead, sigma = lam[k], float(lam[k].real)
    resolvable = options.window.e_folds / options.window.t_max
    near = seen & (lam.real >= sigma - NEAR * max(abs(sigma), resolvable))
    oscillating = near & (lam.imag != 0)
    behind = seen & ~near & (amp > SETTLED * amp[k])  # further left, but larger at the start
    discard = 0.0
    if behind.any():
        discard = float(np.max(np.log(amp[behind] / (SETTLED * amp[k])) / (sigma - lam[behind].real)))
    wanted = {"growth": options.window.e_folds / abs(sigma) if sigma else math.inf}
    if oscillating.any():
        wanted["periods"] = options.window.periods * TWO_PI / float(np.abs(lam[oscillating].imag).min())
    reason = max(wanted, key=wanted.__getitem__)
    fitted = wanted[reason]
    room = linear_stretch(sigma, options) - discard
    if fitted > room:
        least = LEAST_PEAKS * math.pi / abs(lead.imag) if lead.imag else 0.0
        fitted, reason = (room, "linear") if room >= least else (least, "peaks")
    seconds = discard + fitted
    if not seconds <= options.window.t_max:
        seconds, reason = options.window.t_max, "cap"
    dt = seconds / (options.samples - 1)
    if oscillating.any():
        dt = min(dt, TWO_PI / (PER_PERIOD * float(np.abs(lam[oscillating].imag).max())))
    return Window(float(seconds), reason, float(dt), complex(lead), min(discard, seconds))


def linear_stretch(sigma: float, options: ClassifyOptions) -> float:
    """How long an envelope growing or decaying at `sigma` (1/s) stays linear: it grows by
    `decades` (towards saturation), or decays to FLOOR_MARGIN decades above the integrators'
    absolute tolerance (at least one decade below the perturbation)."""
    if sigma == 0:
        return math.inf
    above_noise = math.log10(options.amplitude / options.integrator.atol) - FLOOR_MARGIN
    decades = options.decades if sigma > 0 else max(min(options.decades, above_noise), 1.0)
    return decades * math.log(10.0) / abs(sigma)


class ModelExchangeRun:
    """A run of x' = f(x, p) from x0 with the output `name` sampled every dt, continued by
    `advance`: each stretch is a new integration from the last sample (the model is
    autonomous), so a run can be made longer once its verdict is known to need it."""

    def __init__(self, system: FmuSystem, x0: Array, p: Array, name: str, dt: float,
                 integrator: IntegratorOptions, progress: bool = False) -> None:
        self.system, self.p, self.name, self.dt = system, p, name, float(dt)
        self.integrator, self.progress = integrator, progress
        self.t = np.zeros(1)
        self.x = np.asarray(x0, dtype=float)[:, None]
        self.y = read_output(system, self.x, p, name)
        self.success, self.message = True, "reached t_end"
        self.calls: dict[str, int] = {}

    def advance(self, t_end: float) -> None:
        """Integrate on to the last sample at or before t_end (to round-off)."""
        first, last = self.t.size, int(math.floor(t_end / self.dt + 1e-9))
        if last < first or not self.success:
            return
        t0 = float(self.t[-1])
        local = np.arange(first, last + 1) * self.dt - t0
        run = integrate(self.system, self.x[:, -1], self.p, float(local[-1]), self.integrator,
                        t_eval=local, progress=self.progress, description=f"classify {self.name}")
        self.t = np.concatenate([self.t, np.arange(first, first + run.t.size) * self.dt])
        self.x = np.hstack([self.x, run.x])
        self.y = np.concatenate([self.y, read_output(self.system, run.x, self.p, self.name)])
        for key, count in run.calls.items():
            self.calls[key] = self.calls.get(key, 0) + count
        self.success = run.success
        self.message = (run.message if run.success or t0 == 0
                        else f"{run.message} (continuing from t = {t0:.6g})")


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
    `perturbation` defaults to amplitude * nominal in every state (`default_perturbation`,
    within the declared ranges). With t_end = AUTO the
    window is planned from the linearisation and the run continued until decided.
    """
    start = time.perf_counter()
    x_eq = np.asarray(x_eq, dtype=float)
    dx = (default_perturbation(system, x_eq, options.amplitude) if perturbation is None
          else np.asarray(perturbation, float))
    name = output or system.state_names[0]
    y_eq = read_output(system, x_eq[:, None], p, name)[0]
    if math.isinf(options.t_end):
        window = plan_window(*linear_modes(system, x_eq, p, name, dx), options)
        run = ModelExchangeRun(system, x_eq + dx, p, name, window.dt, options.integrator, progress)

        def advance(t_end: float) -> tuple[Array, Array, bool]:
            run.advance(t_end)
            return run.t, run.y - y_eq, run.success

        decision = run_until_decided(advance, window_judge(window, options), window.seconds,
                                     options.window.t_max)
        message = run.message if run.success else f"integration incomplete ({run.message})"
        return judge_decided(name, run.t, run.y, y_eq, options, window, decision, run.success,
                             message, start, run.calls)
    run = ModelExchangeRun(system, x_eq + dx, p, name, options.t_end / (options.samples - 1),
                           options.integrator, progress)
    run.advance(options.t_end)
    message = run.message if run.success else f"integration incomplete ({run.message})"
    return judge(name, run.t, run.y, y_eq, options, run.success, message, start, run.calls)


def window_judge(window: Window, options: ClassifyOptions) -> Judge:
    """`judge_rate` for a run of the automatic `window`: its discarded start, the fit's band."""
    return lambda t, d: judge_rate(t, d, window.fraction(t[-1]), options.decades, options.window)


def judge_decided(name: str, t: Array, y: Array, y_eq: float, options: ClassifyOptions,
                  window: Window, decision: Decision, success: bool, message: str, start: float,
                  calls: dict[str, int]) -> ClassifyResult:
    """The verdict of an automatic window's run (by whichever interface it was integrated)."""
    _, tp, dp = envelope_rate(t, y - y_eq, window.fraction(t[-1]))
    note = (f"window {decision.t_end:.4g} s ({decision.reason(window.reason)}; planned "
            f"{window.seconds:.4g} s, {window.reason}; the first {window.discard:.3g} s not fitted)")
    return ClassifyResult(decision.verdict, decision.rate, success, f"{message}; {note}", name, t, y,
                          tp, dp, time.perf_counter() - start, calls, window, decision)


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
