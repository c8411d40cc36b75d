"""The analysis steps of the paper on any FMU: settle, continue one branch, sweep a second
parameter (quasi-2-parameter; branches in parallel and resumable, see `harness.parallel`
and `harness.resume`), and the files each step writes.

These functions tie `harness.fmi` (the FMU as a system) to `continuation` (the numerics); the
command line in `harness.cli` only parses arguments and calls them.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence

import numpy as np

from continuation import Branch, ContinuationOptions, Steps

from . import results
from .errors import FmiCallError, FmuError, FmuWorkerError, NonFiniteError, SettleError
from .figure_process import Figure, FigureProcess
from .fmi.archive import check_fmu
from .fmi.bindings import declared_range
from .fmi.fmu import FmuModel
from .fmi.isolation import IsolatedModel, IsolationOptions, open_system
from .parallel import Parallel, run_tasks
from .progress import progress_bar
from .results import save_figure, write_json_atomic
from .resume import load_finished
from .settle import SettleOptions, settle
from .timedomain import default_perturbation

SWEEP_SCHEMA = "fmubif.sweep/1"


@dataclass(frozen=True)
class BranchRequest:
    """One equilibrium branch of an FMU: `parameter` from `start` to `stop`, `values` set."""

    fmu: Path
    parameter: str
    start: float
    stop: float
    values: Mapping[str, float] = field(default_factory=dict)
    points: int = 400            # point budget of the continuation
    steps: float = 80.0          # the initial step is |stop - start| / steps
    settle: SettleOptions = SettleOptions()
    isolate: Optional[bool] = None  # a worker process; None: for FMUs not built by fmubif
    isolation: IsolationOptions = IsolationOptions()


@dataclass
class BranchRun:
    """A computed branch with what it cost."""

    branch: Branch
    fmu: dict[str, str]
    seconds: dict[str, float]
    calls: dict[str, int]


def fmu_record(model: FmuModel | IsolatedModel) -> dict[str, str]:
    return {"path": str(model.path), "guid": model.guid, "model_name": model.model_name}


def variable_units(fmu: Path | str, names: Iterable[str]) -> dict[str, str]:
    """The unit the model description of `fmu` declares for each of `names` that has one
    (on the variable or its type), for the figures' axes; none if the FMU is gone."""
    try:
        md = check_fmu(fmu)
    except FmuError:
        return {}
    variables = {v.name: v for v in md.modelVariables}
    units = {}
    for name in names:
        v = variables.get(name)
        unit = v and (v.unit or getattr(v.declaredType, "unit", None))
        if unit:
            units[name] = unit
    return units


def parameter_range(request: BranchRequest, md: Any) -> tuple[float, float]:
    """The range the model description `md` declares for the branch's parameter, said in a
    warning where the branch asked for more (the FMU would refuse the values beyond it)."""
    var = next(v for v in md.modelVariables if v.name == request.parameter)
    declared = declared_range(var)
    lo, hi = sorted((request.start, request.stop))
    if lo < declared[0] or hi > declared[1]:
        warnings.warn(f"{request.fmu}: {request.parameter} is declared within "
                      f"[{declared[0]:g}, {declared[1]:g}]: the branch from {request.start:g} "
                      f"to {request.stop:g} stops at that range", stacklevel=2)
    return declared


def no_hopf_reason(branches: Sequence[Branch]) -> str:
    """Why there are no Hopf curves or limit cycles: no branch has a Hopf point, and how many
    of their points are neutral (where no crossing of the imaginary axis can be located)."""
    points = [pt for b in branches for pt in b.points]
    neutral = sum(pt.stability == "neutral" for pt in points)
    one = len(branches) == 1
    reason = f"no Hopf point (HB) on the {'branch' if one else f'{len(branches)} branches'}"
    if neutral:
        reason += (f"; {neutral} of {'its' if one else 'their'} {len(points)} points are "
                   "neutral (eigenvalues on the imaginary axis within their error bound: an "
                   "undamped mode or a conserved quantity?), where no pair can be seen to "
                   "cross it")
    return reason


def continuation_options(request: BranchRequest, residual_floor: float = 0.0,
                         declared: tuple[float, float] = (-math.inf, math.inf)
                         ) -> ContinuationOptions:
    """Step sizes scaled to the parameter range, so the defaults suit any FMU's units; the
    corrector's residual tolerance sits above the FMU's own floor (an FMU that solves
    constraints iteratively cannot return derivatives more exact than its solver). The
    branch stops at the parameter's `declared` range (min, max) if it is narrower."""
    span = abs(request.stop - request.start)
    lo, hi = sorted((request.start, request.stop))
    return ContinuationOptions(
        parameter=request.parameter,
        p_min=max(lo, declared[0]), p_max=min(hi, declared[1]),
        direction=1 if request.stop >= request.start else -1,
        steps=Steps(ds=span / request.steps, ds_min=span * 1e-9, ds_max=span / 20.0,
                    max_points=request.points,
                    residual_tol=max(Steps.residual_tol, 10.0 * residual_floor)))


def warm_start_deviation(system: Any, x: np.ndarray, p: np.ndarray, steps: tuple[float, ...],
                         evaluate: str = "f") -> tuple[np.ndarray, np.ndarray]:
    """system.<evaluate>(x, p) (f or jac_x), and how much each entry of it changes (max abs)
    when the FMU's inner solver was last at x +- step * nominals (it warm-starts from its
    previous call); a state that such a step would take out of its declared range is moved
    the other way only (an FMU may refuse it there)."""
    fun = getattr(system, evaluate)
    f0 = fun(x, p)
    deviation = np.zeros_like(f0)
    for step in steps:
        for sign in (1.0, -1.0):
            system.f(x + default_perturbation(system, x, sign * step), p)
            deviation = np.maximum(deviation, np.abs(fun(x, p) - f0))
    return f0, deviation


def warm_start_spread(system: Any, x: np.ndarray, p: np.ndarray,
                      steps: tuple[float, ...]) -> tuple[np.ndarray, float]:
    """f(x), and the largest change of an entry of f(x) with the warm start."""
    f0, deviation = warm_start_deviation(system, x, p, steps)
    return f0, float(np.max(deviation, initial=0.0))


def measure_noise(system: Any, x: np.ndarray, p: np.ndarray) -> float:
    """How exactly the FMU returns f and f_x near x: how much each entry changes when the
    FMU's inner solver starts from elsewhere (warm starts from the last call: a corrector's
    iterates jump by up to a percent of the nominals). Sets system.jacobian_noise, which
    continuation judges eigenvalues against, and returns the residual floor: the largest
    change of f, or |f(x)| at the equilibrium."""
    f0, spread = warm_start_spread(system, x, p, (1e-3, 1e-2))
    system.jacobian_noise = warm_start_deviation(system, x, p, (1e-3,), "jac_x")[1]
    return max(float(np.max(np.abs(f0), initial=0.0)), spread)


def run_branch(request: BranchRequest, progress: bool = False) -> BranchRun:
    """Settle at the start value (the paper's loop 1), then continue (loop 2)."""
    values = {k: v for k, v in request.values.items() if k != request.parameter}
    start_values = {**values, request.parameter: request.start}
    # the solver's scipy imports, here: while an isolation worker started early gets ready
    from continuation import continue_equilibrium

    with open_system(request.fmu, [request.parameter], start_values, isolate=request.isolate,
                     options=request.isolation) as system:
        model = system.model
        t0 = time.perf_counter()
        eq = settle(system, [request.start], request.settle, progress=progress)
        t1 = time.perf_counter()
        bar = progress_bar(progress, total=abs(request.stop - request.start),
                           desc=f"branch in {request.parameter}", leave=False,
                           bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} [{elapsed}<{remaining}]")

        def advance(_: int, p: float) -> None:
            bar.n = min(bar.total, abs(p - request.start))
            bar.refresh()

        declared = parameter_range(request, model.model_description)
        try:
            floor = measure_noise(system, eq.x, np.array([request.start]))
            branch = continue_equilibrium(system, eq.x, [request.start],
                                          continuation_options(request, floor, declared),
                                          progress=advance)
        finally:
            bar.close()
        t2 = time.perf_counter()
        branch.fixed = dict(values)
        return BranchRun(branch=branch, fmu=fmu_record(model),
                         seconds={"settle": eq.seconds, "continuation": t2 - t1, "total": t2 - t0},
                         calls=model.counters.as_dict())


def write_branch(run: BranchRun, out: Path, y: str | int = "norm", overwrite: bool = False,
                 figures: Optional[FigureProcess] = None) -> list[Path]:
    """branch.json, the branch figure (drawn from the document, as `fmubif plot` does; by
    `figures` if given) and timing.json of one branch; branch.json keeps the state drawn, for
    redrawing. The figure comes last: if it fails, the documents are written."""
    b = run.branch
    doc = {**b.to_dict(fmu=run.fmu), "plot_state": y,
           "units": variable_units(run.fmu["path"], [b.parameter, *b.fixed, *b.state_names])}
    document = write_json_atomic(out / "branch.json", doc, overwrite)
    timing = write_json_atomic(out / "timing.json", {"seconds": run.seconds, "calls": run.calls},
                               overwrite)
    if figures is not None:
        drawn = figures.draw([Figure("branch", str(document), str(out / "branch.png"), overwrite)])
    elif not results.figure_formats:  # --figures none
        drawn = []
    else:
        from . import plots  # here: a command whose plotting process draws needs none of it

        drawn = save_figure(plots.branch_figure(Branch.from_dict(doc), y, doc["units"]),
                            out / "branch.png", overwrite)
    return [document, *drawn, timing]


# ---- quasi-2-parameter sweep ---------------------------------------------------------------

def sweep_values(lo: float, hi: float, count: int) -> list[float]:
    if count < 1:
        raise ValueError(f"a sweep needs at least one value, got {count}")
    return [float(v) for v in np.linspace(lo, hi, count)]


def hopf_boundary(branches: Sequence[Branch], across: str) -> list[dict[str, Any]]:
    """Every Hopf point of every branch, as points of the stability boundary."""
    return [{branch.parameter: sp.p, across: branch.fixed[across], "label": sp.label,
             "omega": sp.omega, "first_lyapunov": sp.first_lyapunov,
             "first_lyapunov_error": sp.first_lyapunov_error, "criticality": sp.criticality}
            for branch in branches for sp in branch.special if sp.label == "HB"]


@dataclass
class SweepRun:
    """The branches of a sweep (in the order of the sweep values), the sweep values whose
    branch could not be computed, and those whose finished branch an earlier run left."""

    parameter: str
    across: str
    runs: list[BranchRun]
    failed: list[dict[str, Any]]
    resumed: list[float] = field(default_factory=list)


def sweep_document(sweep: SweepRun) -> dict[str, Any]:
    units = variable_units(sweep.runs[0].fmu["path"], [sweep.parameter, sweep.across]) if sweep.runs else {}
    return {"schema": SWEEP_SCHEMA, "parameter": sweep.parameter, "across": sweep.across,
            "units": units, "branches": [r.branch.to_dict(fmu=r.fmu) for r in sweep.runs],
            "boundary": hopf_boundary([r.branch for r in sweep.runs], sweep.across),
            "failed": sweep.failed}


def branch_file(out: Path, across: str, value: float) -> Path:
    return out / "branches" / f"{across}={value:.9g}.json"


def branch_settings(request: BranchRequest) -> dict[str, Any]:
    """What determines a branch, for a resumable folder's manifest (the FMU by path and GUID:
    a rebuilt FMU with other parameters must not be mixed with the old one's results)."""
    return {"fmu": str(Path(request.fmu).resolve()), "guid": check_fmu(Path(request.fmu)).guid,
            "parameter": request.parameter, "start": request.start, "stop": request.stop,
            "values": dict(request.values), "points": request.points, "steps": request.steps,
            "settle": asdict(request.settle), "isolate": request.isolate}


def branch_record(run: BranchRun) -> dict[str, Any]:
    """A sweep's branch file: the branch document with what it cost."""
    return {**run.branch.to_dict(fmu=run.fmu), "timing": {"seconds": run.seconds, "calls": run.calls}}


def branch_from_record(doc: Mapping[str, Any]) -> BranchRun:
    timing = doc.get("timing", {})
    return BranchRun(branch=Branch.from_dict(dict(doc)), fmu=dict(doc["fmu"]),
                     seconds=dict(timing.get("seconds", {})), calls=dict(timing.get("calls", {})))


def sweep_task(request: BranchRequest, progress: bool = False) -> BranchRun | dict[str, str]:
    """One branch of a sweep, in whichever process runs it; an FMU failure comes back as
    {"error": message} so that the sweep goes on."""
    try:
        return run_branch(request, progress=progress)
    except (SettleError, FmiCallError, NonFiniteError, FmuWorkerError) as exc:
        return {"error": str(exc)}


def run_sweep(request: BranchRequest, across: str, values: Sequence[float],
              progress: bool = False, out: Optional[Path] = None, overwrite: bool = False,
              parallel: Parallel = Parallel(), resume: bool = False) -> SweepRun:
    """One branch in request.parameter for each value of `across`.

    A branch whose FMU fails (no equilibrium, an FMI error, non-finite derivatives) is
    recorded in `failed` and the sweep goes on; with `out`, every finished branch is written
    to out/branches/ at once, so an interruption loses nothing finished, and with `resume`
    the branches found there are read back instead of computed (failures are retried).
    """
    values = [float(v) for v in values]
    done: dict[int, BranchRun | dict[str, str]] = {}
    resumed = []
    if resume and out is not None:
        for i, v in enumerate(values):
            doc = load_finished(branch_file(out, across, v))
            if doc is not None:
                done[i] = branch_from_record(doc)
                resumed.append(v)
    todo = [i for i in range(len(values)) if i not in done]

    def finished(k: int, result: BranchRun | dict[str, str]) -> None:
        i = todo[k]
        done[i] = result
        if out is not None and isinstance(result, BranchRun):
            write_json_atomic(branch_file(out, across, values[i]), branch_record(result), overwrite)

    tasks = [replace(request, values={**request.values, across: values[i]}) for i in todo]
    # in this process each branch's points get a bar of their own under the sweep's
    one_by_one = parallel.jobs == 1 and parallel.scheduler is None
    task = partial(sweep_task, progress=progress and one_by_one)
    run_tasks(task, tasks, finished, parallel, progress, description=f"sweep over {across}")
    sweep = SweepRun(request.parameter, across, [], [], resumed)
    for i, v in enumerate(values):
        result = done[i]
        if isinstance(result, BranchRun):
            sweep.runs.append(result)
        else:
            sweep.failed.append({across: v, "error": result["error"]})
    return sweep


def sweep_cost(sweep: SweepRun) -> dict[str, Any]:
    """sweep_timing.json: seconds of each branch, summed calls, and what this run computed."""
    names = sorted({k for r in sweep.runs for k in r.calls})
    return {"seconds": {"branches": [r.seconds for r in sweep.runs]},
            "calls": {k: sum(r.calls.get(k, 0) for r in sweep.runs) for k in names},
            "computed": len(sweep.runs) + len(sweep.failed) - len(sweep.resumed),
            "resumed": list(sweep.resumed)}


def write_sweep(sweep: SweepRun, out: Path, overwrite: bool = False,
                figures: Optional[FigureProcess] = None) -> list[Path]:
    """sweep.json, the sweep figure (Fig. 7a), the boundary figure (Fig. 7b) and
    sweep_timing.json; the figures are drawn from the document, as `fmubif plot` does (by
    `figures` if given), after the documents are written."""
    doc = sweep_document(sweep)
    document = write_json_atomic(out / "sweep.json", doc, overwrite)
    timing = write_json_atomic(out / "sweep_timing.json", sweep_cost(sweep), overwrite)
    if figures is not None:
        drawn = figures.draw([Figure(kind, str(document), str(out / f"{kind}.png"), overwrite)
                              for kind in ("sweep", "boundary")])
    elif not results.figure_formats:  # --figures none
        drawn = []
    else:
        from . import plots

        drawn = [*save_figure(plots.sweep_figure(doc), out / "sweep.png", overwrite),
                 *save_figure(plots.boundary_figure(doc), out / "boundary.png", overwrite)]
    return [document, *drawn, timing]


def hopf_table(branches: Sequence[Branch], across: Optional[str] = None) -> str:
    """A Markdown table of every Hopf point: parameter, sweep value, frequency, l1, criticality."""
    head = [branches[0].parameter if branches else "p"] + ([across] if across else [])
    lines = ["| " + " | ".join(head + ["omega (rad/s)", "f (Hz)", "l1", "criticality"]) + " |",
             "|" + "---|" * (len(head) + 4)]
    for b in branches:
        for sp in b.special_of("HB"):
            cells = [f"{sp.p:.6g}"] + ([f"{b.fixed[across]:.6g}"] if across else [])
            cells += [f"{sp.omega:.6g}" if sp.omega is not None else "-",
                      f"{sp.omega / (2 * np.pi):.4g}" if sp.omega is not None else "-",
                      f"{sp.first_lyapunov:.4g}" if sp.first_lyapunov is not None else "-",
                      sp.criticality or "-"]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
