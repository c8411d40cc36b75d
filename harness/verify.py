"""Verification by time-domain runs on a grid of one or two parameters (the paper's 30
simulations marked s/u/m on its Fig. 7b), and their comparison with the continuation's stability.

Each run is the touchdown, the transient, then growth or decay:
1. touchdown: `settle` time-simulates from the FMU's start values with the grid point
   imposed until the derivatives are small, then Newton polishes the equilibrium (which
   finds it even where it is unstable and the simulation never settles);
2. a small perturbation of that equilibrium (`amplitude` times every state's nominal) is
   simulated, by the FMU itself on its Co-Simulation interface where it has one
   (`harness.cosim`), else on Model Exchange by harness.timedomain (`classify`), and the
   growth or decay rate of one output's oscillation is fitted to its envelope while that
   stays linear (`harness.timedomain.fit_envelope`).
The run starts from the perturbed equilibrium rather than classifying the touchdown itself:
where the equilibrium is unstable the touchdown's oscillation grows into the limit cycle
during the transient (the Hopf points are supercritical), so its envelope would show
saturation rather than growth, and a slowly growing mode would hide under the decaying
transient. From a small perturbation the envelope is the leading mode's, and the fitted
rate is the real part of its eigenvalue, which the continuation computes independently.

How long a run is: by default (t_end = AUTO) each run's window comes from the linearisation
at its equilibrium (harness.timedomain.plan_window: several periods of the slowest
oscillation near the imaginary axis that the output sees, a few e-folds of the leading
mode's growth or decay), and the run is continued until its rate is decided, up to a cap
where it is 'm'. A fixed window suits one grid point and misjudges another: 5 s showed less
than one period of a 1 rad/s mode, and a slow mode's growth hid in it. A given t_end still
fixes every run's window (and rate_tol decides 'm').
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from itertools import product
from pathlib import Path
from typing import Any, Literal, Mapping, Optional, Sequence

import numpy as np

from .cosim import CoSimulation, classify_cosim, start_problem
from .errors import FmiCallError, FmuError, FmuWorkerError, NonFiniteError, SettleError
from .fmi.archive import check_fmu
from .fmi.isolation import IsolatedFmuSystem, IsolationOptions, open_system, should_isolate
from .fmi.system import FmuSystem
from .hopf_region import interval_edges
from .parallel import Parallel, run_tasks
from .results import save_figure, write_json_atomic
from .resume import load_finished, plain
from .settle import SettleOptions, settle
from .timedomain import (AUTO, ClassifyOptions, ClassifyResult, WindowOptions, classify,
                         default_perturbation, fit_envelope, judge_decided, linear_modes,
                         plan_window, read_output, run_until_decided, window_judge)

VERIFY_SCHEMA = "fmubif.verify/1"
# A Hopf point or crossing this close to zero, relative to the primary parameter's range (a
# damping crossing 0, say), is measured from in units of the range, not of itself.
NEAR_ZERO = 0.01
Axis = tuple[str, tuple[float, ...]]
INTERFACES = ("auto", "CoSimulation", "ModelExchange")
ISOLATED = ("it runs isolated, and Co-Simulation would load it into this process "
            "(--no-isolate allows it)")


@dataclass(frozen=True)
class VerifyOptions:
    """output: the state or variable whose oscillation is classified (default: first state).
    t_end: simulated time after the perturbation (s), or AUTO (the default): each run's
        window planned from the linearisation at its equilibrium and the run continued until
        its rate is decided (`window`). A fixed window must be long enough for a few periods
        and for the growth or decay to show, short enough that growth is still growth.
    amplitude: the perturbation, relative to each state's nominal value.
    rate_tol: with a fixed t_end, |growth rate| (1/s) at or below which the run is 'm'
        (marginal); an automatic window calls 'm' what is still undecided at window.t_max.
    decades: the rate is fitted while the envelope stays within this many decades of its
        start (see `fit_envelope`); the perturbation should sit that far above the noise.
    samples: output samples over the (planned) window.
    settle: the touchdown; 10 s of it, since where the equilibrium is unstable it never
        settles and Newton finds the equilibrium from wherever the run got to.
    interface: which interface integrates the perturbed run. "auto": Co-Simulation (the FMU
        integrates itself, harness.cosim) where the FMU can start it from a chosen state,
        else Model Exchange with harness.timedomain; a failed Co-Simulation run is repeated
        on Model Exchange, and its message says so.
    tolerance: the Co-Simulation run's relative tolerance. fmubif's FMUs take their
        absolute tolerances as it times the nominals, so 1e-8 is the Model Exchange runs'
        absolute tolerance (1e-8 * nominal); at 1e-6 they sit only two decades below a
        1e-4 perturbation and a slowly decaying run can seem to grow.
    window: the automatic window: periods, e-folds, when a rate is decided, the cap."""

    output: Optional[str] = None
    t_end: float = AUTO
    amplitude: float = 1e-4
    rate_tol: float = 0.05
    decades: float = 3.0
    samples: int = 4000
    settle: SettleOptions = SettleOptions(t_max=10.0)
    interface: Literal["auto", "CoSimulation", "ModelExchange"] = "auto"
    tolerance: float = 1e-8
    window: WindowOptions = WindowOptions()

    def __post_init__(self) -> None:
        if not self.t_end > 0:
            raise ValueError(f"t_end must be positive seconds or AUTO (inf), got {self.t_end!r}")
        if self.interface not in INTERFACES:
            raise ValueError(f"interface must be one of {', '.join(map(repr, INTERFACES))}, "
                             f"got {self.interface!r}")
        if not 0 < self.tolerance < 1:
            raise ValueError(f"tolerance must be in (0, 1), got {self.tolerance!r}")

    @property
    def automatic(self) -> bool:
        return math.isinf(self.t_end)

    def classify_options(self) -> ClassifyOptions:
        return ClassifyOptions(t_end=self.t_end, amplitude=self.amplitude, rate_tol=self.rate_tol,
                               samples=self.samples, decades=self.decades, window=self.window)


def check_axes(axes: Sequence[Axis]) -> None:
    """One or two axes of different parameters, whose runs' files (`run_file`) differ;
    ValueError naming the axis otherwise."""
    names = [name for name, _ in axes]
    if len(axes) not in (1, 2):
        raise ValueError(f"one or two grid axes, got {len(axes)} ({', '.join(names) or 'none'})")
    if len(names) == 2 and names[0] == names[1]:
        raise ValueError(f"the axis {names[0]!r} is given twice; the two axes must be different "
                         "parameters")
    for name, values in axes:
        labels = [f"{v:.9g}" for v in values]
        repeated = next((label for i, label in enumerate(labels) if label in labels[:i]), None)
        if repeated is not None:
            raise ValueError(f"the axis {name!r} has the value {repeated} more than once, and "
                             "its runs would share one file")


@dataclass(frozen=True)
class VerifyRequest:
    """Time-domain runs at every point of the grid axes[0] (x axes[1]), `values` fixed."""

    fmu: Path
    axes: tuple[Axis, ...]
    values: Mapping[str, float] = field(default_factory=dict)
    options: VerifyOptions = VerifyOptions()
    isolate: Optional[bool] = None  # a worker process; None: for FMUs not built by fmubif
    isolation: IsolationOptions = IsolationOptions()

    def __post_init__(self) -> None:
        check_axes(self.axes)

    def points(self) -> list[dict[str, float]]:
        """The grid, the first axis varying fastest."""
        names = [name for name, _ in self.axes]
        grids = [values for _, values in reversed(self.axes)]
        return [dict(zip(names, map(float, reversed(combo)))) for combo in product(*grids)]


@dataclass(frozen=True)
class RunSpec:
    """One run, as plain data for whichever process runs it."""

    fmu: Path
    point: Mapping[str, float]
    values: Mapping[str, float]
    options: VerifyOptions
    isolate: Optional[bool] = None
    isolation: IsolationOptions = IsolationOptions()


@dataclass
class VerifyRun:
    """Finished runs in grid order, failed ones, and the grid points an earlier run left."""

    request: VerifyRequest
    fmu: dict[str, str]
    runs: list[dict[str, Any]]
    failed: list[dict[str, Any]]
    resumed: list[dict[str, float]] = field(default_factory=list)


def _finite(value: float) -> Optional[float]:
    return float(value) if math.isfinite(value) else None


def verify_task(spec: RunSpec) -> dict[str, Any]:
    """Touchdown, transient, classification of one grid point: a verify.json run, or
    {"error": ...} when the FMU finds no equilibrium there, fails, or (isolated) crashes or
    hangs."""
    values = {**spec.values, **spec.point}
    try:
        # every value before initialisation: cheap for every kind of variable, and the
        # FMU computes its start (touchdown) state with them
        with open_system(spec.fmu, [], values, isolate=spec.isolate, options=spec.isolation) as system:
            model = system.model
            eq = settle(system, [], spec.options.settle)
            result, interface = perturbed_run(system, eq.x, values, spec.options)
            fmu = {"path": str(model.path), "guid": model.guid, "model_name": model.model_name}
            calls = {**result.calls, **model.counters.as_dict()}  # + fmi2DoStep calls of a CS run
    except (SettleError, FmiCallError, NonFiniteError, FmuWorkerError) as exc:
        return {**spec.point, "error": str(exc)}
    rate, verdict, window = _verdict(result, spec.options)
    return {**spec.point, "verdict": verdict, "growth_rate": _finite(rate),
            "seconds": eq.seconds + result.seconds, "output": result.output, "interface": interface,
            "success": bool(result.success), "message": f"{eq.message}; {result.message}",
            **window, "calls": calls, "fmu": fmu}


def _verdict(result: ClassifyResult, options: VerifyOptions) -> tuple[float, str, dict[str, Any]]:
    """The run's rate, verdict, and its window's record: the seconds simulated after the
    perturbation and why ("fixed", or the automatic window's reason)."""
    if result.decision is None:  # a fixed window: the rate while the envelope stays linear
        fixed = {"window": options.t_end, "window_reason": "fixed"}
        fit = fit_envelope(result.peak_t, result.peak_y, options.decades)
        if fit is None:  # no oscillation: classify's fit of |output| itself stands
            return result.rate, result.verdict, fixed
        verdict = "m" if abs(fit.rate) <= options.rate_tol else ("u" if fit.rate > 0 else "s")
        return fit.rate, verdict, fixed
    decision, lead = result.decision, result.window.leading
    return result.rate, result.verdict, {
        "window": decision.t_end, "window_reason": decision.reason(result.window.reason),
        "decided": decision.decided, "leading_eigenvalue": [lead.real, lead.imag]}


def perturbed_run(system: FmuSystem | IsolatedFmuSystem, x_eq: np.ndarray, values: Mapping[str, float],
                  options: VerifyOptions) -> tuple[ClassifyResult, str]:
    """The perturbed run from the equilibrium x_eq, on the interface `options` asks for, and
    the interface it ran on. An isolated FMU runs on Model Exchange, through its worker: a
    Co-Simulation run would load the FMU into this process."""
    problem = start_problem(system.model.model_description)
    if isinstance(system, IsolatedFmuSystem):
        problem = problem or ISOLATED
    if options.interface == "CoSimulation" and problem:
        raise FmuError(system.model.path, f"verify cannot use Co-Simulation: {problem}")
    if options.interface != "ModelExchange" and not problem:
        try:
            if options.automatic:
                return cosim_until_decided(system, x_eq, values, options), "CoSimulation"
            return classify_cosim(system, x_eq, [], values, options.output, options.classify_options(),
                                  options.tolerance), "CoSimulation"
        except (FmiCallError, NonFiniteError) as exc:
            if options.interface == "CoSimulation":
                raise
            failure = f"Co-Simulation failed ({exc}); integrated on Model Exchange instead"
    else:
        failure = ""
    result = classify(system, x_eq, [], output=options.output, options=options.classify_options())
    if failure:
        result.message = f"{failure}; {result.message}"
    return result, "ModelExchange"


def cosim_until_decided(system: FmuSystem, x_eq: np.ndarray, values: Mapping[str, float],
                        options: VerifyOptions) -> ClassifyResult:
    """The perturbed run on Co-Simulation with an automatic window: planned from the Model
    Exchange side's Jacobian at x_eq, the same instance stepped on until the rate is decided."""
    start = time.perf_counter()
    settings = options.classify_options()
    name = options.output or system.state_names[0]
    dx = default_perturbation(system, x_eq, settings.amplitude)
    window = plan_window(*linear_modes(system, x_eq, [], name, dx), settings)
    y_eq = read_output(system, x_eq[:, None], [], name)[0]
    initial = {**values, **dict(zip(system.state_names, map(float, x_eq + dx)))}
    with CoSimulation(system.model.path, initial, [name], window.dt, options.tolerance,
                      instance_name="fmubif-verify") as run:

        def advance(t_end: float) -> tuple[np.ndarray, np.ndarray, bool]:
            run.advance(t_end)
            return run.t, run.y[0] - y_eq, True

        decision = run_until_decided(advance, window_judge(window, settings), window.seconds,
                                     settings.window.t_max)
        t, y, steps = run.t, run.y[0], run.steps
    message = f"Co-Simulation, {steps} fmi2DoStep calls at rtol {options.tolerance:g}"
    return judge_decided(name, t, y, y_eq, settings, window, decision, True, message, start,
                         {"do_step": steps})


def run_file(out: Path, point: Mapping[str, float]) -> Path:
    return out / "runs" / (",".join(f"{k}={v:.9g}" for k, v in point.items()) + ".json")


def run_verify(request: VerifyRequest, progress: bool = False, out: Optional[Path] = None,
               overwrite: bool = False, parallel: Parallel = Parallel(),
               resume: bool = False) -> VerifyRun:
    """Every grid point's run; each finished run written to out/runs/ at once, and with
    `resume` the runs found there read back instead of computed (failures are retried)."""
    if request.options.interface == "CoSimulation":
        md = check_fmu(request.fmu)
        isolated = request.isolate if request.isolate is not None else should_isolate(md)
        problem = ISOLATED if isolated else start_problem(md)
        if problem:
            raise FmuError(request.fmu, f"verify cannot use Co-Simulation: {problem}")
    points = request.points()
    records, resumed = run_points([RunSpec(request.fmu, p, dict(request.values), request.options,
                                           request.isolate, request.isolation) for p in points],
                                  progress, out, overwrite, parallel, resume)
    runs = [r for r in records if "error" not in r]
    fmu = runs[0]["fmu"] if runs else {"path": str(request.fmu), "guid": check_fmu(request.fmu).guid}
    return VerifyRun(request, fmu, runs, [r for r in records if "error" in r], resumed)


def run_points(specs: Sequence[RunSpec], progress: bool = False, out: Optional[Path] = None,
               overwrite: bool = False, parallel: Parallel = Parallel(), resume: bool = False
               ) -> tuple[list[dict[str, Any]], list[dict[str, float]]]:
    """The runs of any list of points (a grid's, or the study's beside its Hopf curves), in
    their order: a verify.json run or {"error": ...} each, and the points read back. Each
    finished run is written to out/runs/ at once; with `resume` those found there are read
    back instead of computed (failures are retried)."""
    done: dict[int, dict[str, Any]] = {}
    resumed = []
    if resume and out is not None:
        for i, spec in enumerate(specs):
            doc = load_finished(run_file(out, spec.point))
            if doc is not None:
                done[i] = doc
                resumed.append(dict(spec.point))
    todo = [i for i in range(len(specs)) if i not in done]

    def finished(k: int, record: dict[str, Any]) -> None:
        i = todo[k]
        done[i] = record
        if out is not None and "error" not in record:
            write_json_atomic(run_file(out, specs[i].point), record, overwrite)

    run_tasks(verify_task, [specs[i] for i in todo], finished, parallel, progress,
              description="time-domain runs")
    return [done[i] for i in range(len(specs))], resumed


def verify_settings(request: VerifyRequest) -> dict[str, Any]:
    """What determines the runs, for a resumable folder's manifest."""
    return {"fmu": str(Path(request.fmu).resolve()), "guid": check_fmu(request.fmu).guid,
            "axes": [[name, list(values)] for name, values in request.axes],
            "values": dict(request.values), "options": asdict(request.options),
            "isolate": request.isolate}


def verify_document(run: VerifyRun) -> dict[str, Any]:
    names = [name for name, _ in run.request.axes]
    keep = (*names, "verdict", "growth_rate", "seconds", "output", "interface", "success", "message",
            "window", "window_reason", "decided", "leading_eigenvalue")
    from .analysis import variable_units

    return {"schema": VERIFY_SCHEMA, "fmu": run.fmu, "axes": names,
            "units": variable_units(run.request.fmu, names),
            "fixed": dict(run.request.values), "options": plain(asdict(run.request.options)),
            "runs": [{k: r[k] for k in keep if k in r} for r in run.runs],  # older runs: no interface, window
            "failed": run.failed}


def verify_cost(run: VerifyRun) -> dict[str, Any]:
    names = sorted({k for r in run.runs for k in r["calls"]})
    return {"seconds": {"runs": [r["seconds"] for r in run.runs],
                        "total": sum(r["seconds"] for r in run.runs)},
            "calls": {k: sum(r["calls"].get(k, 0) for r in run.runs) for k in names},
            "computed": len(run.runs) + len(run.failed) - len(run.resumed),
            "resumed": run.resumed}


def write_verify(run: VerifyRun, out: Path, overwrite: bool = False) -> list[Path]:
    """verify.json, verify.png/.pdf (the verdicts on their grid) and verify_timing.json."""
    from .plots import verify_figure

    doc = verify_document(run)
    written = [write_json_atomic(out / "verify.json", doc, overwrite)]
    if doc["runs"]:
        written += save_figure(verify_figure(doc), out / "verify.png", overwrite)
    written.append(write_json_atomic(out / "verify_timing.json", verify_cost(run), overwrite))
    return written


# ---- agreement with the continuation ------------------------------------------------------

@dataclass(frozen=True)
class Comparison:
    """One run against the continuation: the equilibrium's predicted stability there
    (neutral: between neutral points of the branch, where only a marginal 'm' agrees), and
    the distance in the primary parameter to the nearest Hopf edge, relative to that edge
    (`offset_scale`: to the parameter's range for an edge near zero)."""

    point: Mapping[str, float]
    verdict: str
    predicted_stable: bool
    distance: float
    predicted_neutral: bool = False

    @property
    def predicted(self) -> str:
        return "neutral" if self.predicted_neutral else "stable" if self.predicted_stable \
            else "unstable"

    @property
    def agrees(self) -> bool:
        return self.verdict == {"neutral": "m", "stable": "s", "unstable": "u"}[self.predicted]


Edges = list[tuple[float, float, bool, bool]]  # (lo, hi, lo is a bifurcation, hi is one)


def _edges_at(sweep: Mapping[str, Any], level: float) -> Edges:
    """Unstable intervals at `level` of the second parameter: a branch's own, or linear
    interpolation between the two neighbouring branches when they have as many intervals
    (else the nearer one's; outside the sweep, the nearest branch's)."""
    across = sweep["across"]
    branches = sorted(sweep["branches"], key=lambda b: b["fixed"][across])
    levels = np.array([b["fixed"][across] for b in branches], dtype=float)
    if not branches:
        raise ValueError("the sweep has no branches to compare the runs with")
    k = int(np.searchsorted(levels, level))
    if k < len(levels) and levels[k] == level or k in (0, len(levels)):
        return interval_edges(branches[min(k, len(levels) - 1)])
    below, above = interval_edges(branches[k - 1]), interval_edges(branches[k])
    w = (level - levels[k - 1]) / (levels[k] - levels[k - 1])
    if len(below) != len(above):
        return below if w < 0.5 else above
    return [((1 - w) * a[0] + w * b[0], (1 - w) * a[1] + w * b[1], a[2] and b[2], a[3] and b[3])
            for a, b in zip(below, above)]


def compare(verify: Mapping[str, Any], sweep: Mapping[str, Any]) -> list[Comparison]:
    """Every run of verify.json against the stability of sweep.json's branches."""
    parameter, across = sweep["parameter"], sweep["across"]
    missing = {parameter, across} - set(verify["axes"])
    if missing:
        raise ValueError(f"verify.json's grid ({verify['axes']}) lacks {sorted(missing)} "
                         f"of sweep.json")
    points = [pt["p"] for b in sweep["branches"] for pt in b["points"]]
    span = max(points) - min(points) if points else 0.0
    out = []
    for run in verify["runs"]:
        p, level = run[parameter], run[across]
        edges = _edges_at(sweep, level)
        stable = not any(lo < p < hi for lo, hi, _, _ in edges)
        hopf = [e for lo, hi, is_lo, is_hi in edges for e, is_e in ((lo, is_lo), (hi, is_hi)) if is_e]
        distance = min((abs((p - e) / offset_scale(e, span)) for e in hopf), default=math.inf)
        out.append(Comparison({parameter: p, across: level}, run["verdict"], stable, distance,
                              _neutral_at(sweep, p, level)))
    return out


def offset_scale(value: float, span: float) -> float:
    """What a distance from a Hopf point or a crossing at `value` is measured in: the value
    itself, or the primary parameter's range `span` where the value is within NEAR_ZERO of
    it from zero (a margin of the value would be no distance at all)."""
    return value if abs(value) >= NEAR_ZERO * span else span


def _neutral_at(sweep: Mapping[str, Any], p: float, level: float) -> bool:
    """Whether the branch nearest `level` is neutral on both sides of p (its points'
    `stability`: eigenvalues on the imaginary axis within their error, as an undamped
    chain's all along)."""
    across = sweep["across"]
    branch = min(sweep["branches"], key=lambda b: abs(b["fixed"][across] - level))
    points = sorted(branch["points"], key=lambda pt: pt["p"])
    below = [pt for pt in points if pt["p"] <= p][-1:]
    above = [pt for pt in points if pt["p"] >= p][:1]
    return bool(below and above) and all(pt.get("stability") == "neutral"
                                         for pt in below + above)


def agreement_table(comparisons: Sequence[Comparison], margin: float) -> str:
    """Markdown: every run, its verdict, the continuation's stability, the distance."""
    if not comparisons:
        return "(no runs)"
    names = list(comparisons[0].point)
    lines = ["| " + " | ".join(names) + " | verdict | continuation | distance to HB | agrees |",
             "|" + "---|" * (len(names) + 4)]
    for c in comparisons:
        note = "yes" if c.agrees else ("no" if c.distance > margin else f"(within {margin:.0%})")
        lines.append("| " + " | ".join(f"{c.point[n]:.6g}" for n in names)
                     + f" | {c.verdict} | {c.predicted} | "
                     + (f"{c.distance:.1%}" if math.isfinite(c.distance) else "-") + f" | {note} |")
    return "\n".join(lines)
