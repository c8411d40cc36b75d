"""The key ratio: the stability boundary from the continuation against the same boundary
located by time-domain runs alone, to a stated speed accuracy.

Both sides work on the embedded gear with its study plan (harness.study.PLANS): the plan's
fixed values (damper_scale 0.03), `LOADS` loads spread over the plan's sweep range (fewer than
its 10, so that the benchmark takes minutes; the ratio is per boundary point and does not
depend on the count).

Continuation: `run_sweep`, one branch per load from plan.start to plan.stop, each settled as
the study settles it (plan.settle), with its Hopf points (located by the continuation to
~1e-6 in V, far inside SPEED_TOL).

Time domain: for each load, one run per speed of the plan's grid of runs (its coarse grid in
V, with the branch's ends added), then bisection of every stable/unstable change until the
bracket is SPEED_TOL wide; the boundary is the bracket's midpoint. A run is what `harness.verify` does, with the fastest
time-domain path fmubif has: the equilibrium by `settle` (touchdown, then Newton; on one
Model Exchange instance per load, the speed set as an input, as a branch settles), a
perturbation of `plan.verify.amplitude` times every nominal, then the perturbed run
integrated by CVODE inside the FMU (Co-Simulation, fmi2DoStep; states set before
initialisation), and the envelope's growth rate fitted as verify fits it. Near the boundary the
rate is small, so a run is not of fixed length: it starts at plan.verify.t_end and is
continued as verify continues its automatic windows (`harness.timedomain.run_until_decided`:
the same run, twice as long each time, up to T_MAX) until the fitted rate differs from zero by
RATE_SIGMAS standard errors of the fit, and by at least MIN_CHANGE in log amplitude over the
fitted stretch. A run that reaches T_MAX undecided is counted and classified by the sign of
its rate. CVODE runs at RTOL = 1e-8: the FMU's absolute tolerances are RTOL times the
nominals, and at 1e-6 they sat only two decades below the perturbation; a gear run 1 m/s
above its upper Hopf speed (Re = -0.22 1/s) then grew at +0.78 1/s instead of decaying. At
1e-8 they equal the harness's ME runs' (1e-8 * nominal).

The time-domain side has a wall-clock BUDGET; a model too slow to finish in it (e.g. one with
stiff, lightly damped high-frequency modes, which CVODE must resolve) gets a lower bound on the
ratio, with the loads it finished.

Measured: seconds of each side, the number and simulated seconds of the time-domain runs,
their ratio, and the largest distance between a continuation Hopf speed and the
time-domain boundary that brackets it (which should stay below SPEED_TOL / 2 plus the
error of classifying a run that close to it).
"""
from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import fmpy
import numpy as np

from harness import FmuModel, FmuSystem
from harness.analysis import BranchRequest, run_sweep, sweep_values
from harness.cosim import CoSimulation, start_problem
from harness.fmi.archive import check_fmu
from harness.settle import settle
from harness.study import PLANS, StudyPlan
from harness.timedomain import ClassifyOptions, WindowOptions, judge_rate, run_until_decided

from .models import benchmark_fmu
from .table import Row

MODEL = "NoseGear"
LOADS = 4
SPEED_TOL = 0.05   # m/s: final width of every time-domain bracket
RTOL = 1e-8        # CVODE in the FMU: its atol (RTOL * nominal) as the harness ME runs' (1e-8 * nominal)
T_MAX = 64.0       # s: longest run
RATE_SIGMAS = 4.0  # a rate is decided when it is this many standard errors from zero ...
MIN_CHANGE = 0.1   # ... and the envelope changed by this much (log) over the fitted stretch
BUDGET = 1800.0    # s of wall time for the time-domain side; past it the ratio is a lower bound
DISCARD = ClassifyOptions().discard  # the start of a run left out of the fit, as verify does
DECIDED = WindowOptions(sigmas=RATE_SIGMAS, min_change=MIN_CHANGE, t_max=T_MAX)


@dataclass
class TimeDomainRun:
    """One classified run: the fitted rate (1/s), its standard error, the simulated length."""

    speed: float
    rate: float
    error: float
    t_end: float
    seconds: float
    settle_seconds: float
    decided: bool

    @property
    def stable(self) -> bool:
        return self.rate < 0


class BudgetExhausted(Exception):
    """The time-domain side ran out of its wall-clock budget."""


class CoSimulationRuns:
    """Time-domain runs of one FMU: settle with the harness (Model Exchange), then the
    perturbed run in Co-Simulation, continued until its rate is decided; BudgetExhausted once
    `deadline` (perf_counter seconds) has passed."""

    def __init__(self, fmu: Path, plan: StudyPlan, folder: Path, deadline: float = math.inf) -> None:
        self.fmu, self.plan, self.deadline = fmu, plan, deadline
        self.unzip = Path(fmpy.extract(str(fmu), unzipdir=str(folder)))  # once, not per run
        problem = start_problem(check_fmu(self.unzip))
        if problem:
            raise RuntimeError(f"{fmu}: cannot run Co-Simulation from a state: {problem}")
        self.runs: list[TimeDomainRun] = []
        self.models: list[FmuModel] = []
        self.systems: dict[tuple, FmuSystem] = {}

    def equilibrium(self, values: dict[str, float]) -> tuple[list[str], np.ndarray, np.ndarray]:
        """settle at `values`, on one Model Exchange instance per set of values other than the
        plan's parameter (as a branch settles), so that a run does not pay for loading the FMU."""
        key = tuple(sorted((k, v) for k, v in values.items() if k != self.plan.parameter))
        if key not in self.systems:
            for model in self.models:
                model.close()
            self.models = [FmuModel(self.fmu, start_values=values)]
            self.systems = {key: FmuSystem(self.models[0], parameters=[self.plan.parameter])}
        system = self.systems[key]
        eq = settle(system, [values[self.plan.parameter]], self.plan.verify.settle)
        return list(system.state_names), eq.x, np.asarray(system.nominals)

    def close(self) -> None:
        for model in self.models:
            model.close()
        self.models, self.systems = [], {}

    def classify(self, values: dict[str, float]) -> TimeDomainRun:
        t0 = time.perf_counter()
        if t0 > self.deadline:
            raise BudgetExhausted
        options = self.plan.verify
        names, x_eq, nominals = self.equilibrium(values)
        settled = time.perf_counter() - t0
        output = options.output or names[0]
        if output not in names:
            raise ValueError(f"output {output!r} is not a state; this benchmark reads states only")
        y_eq = x_eq[names.index(output)]
        x0 = x_eq + options.amplitude * nominals
        dt = options.t_end / options.samples
        with CoSimulation(self.unzip, {**values, **dict(zip(names, x0))}, [output], dt, RTOL,
                          instance_name="boundary") as cs:

            def advance(t_end: float) -> tuple[np.ndarray, np.ndarray, bool]:
                while cs.time < t_end - dt / 2:  # in chunks, to honour the deadline
                    if time.perf_counter() > self.deadline:
                        raise BudgetExhausted
                    cs.advance(min(cs.time + 200 * dt, t_end))
                return cs.t, cs.y[0] - y_eq, True

            decision = run_until_decided(
                advance, lambda t, d: judge_rate(t, d, DISCARD, options.decades, DECIDED),
                options.t_end, DECIDED.t_max)
        error = decision.fit.error if decision.fit is not None else math.inf
        run = TimeDomainRun(values[self.plan.parameter], decision.rate, error, decision.t_end,
                            time.perf_counter() - t0, settled, decision.decided)
        self.runs.append(run)
        return run


@dataclass
class LoadResult:
    load: float
    boundaries: list[float] = field(default_factory=list)  # midpoints of the final brackets
    runs: int = 0


def locate(classify: Callable[[float], TimeDomainRun], grid: list[float], tol: float,
           found: list[float]) -> None:
    """Every stability change along `grid`, bisected until its bracket is `tol` wide, appended
    to `found` as it is located."""
    coarse = [classify(v) for v in grid]
    for lo, hi in zip(coarse, coarse[1:]):
        if lo.stable == hi.stable:
            continue
        a, b = lo, hi
        while b.speed - a.speed > tol:
            mid = classify(0.5 * (a.speed + b.speed))
            a, b = (mid, b) if mid.stable == a.stable else (a, mid)
        found.append(0.5 * (a.speed + b.speed))


def coarse_grid(plan: StudyPlan) -> list[float]:
    """The speeds of the plan's grid of runs, and the branch's start and end where the grid
    stops short of them (the continuation covers the whole branch)."""
    (glo, ghi, gn), _ = plan.grid
    lo, hi = sorted((plan.start, plan.stop))
    return sorted({*sweep_values(glo, ghi, gn), lo, hi})


def continuation_boundary(fmu: Path, plan: StudyPlan, loads: list[float]) -> tuple[float, dict[float, list[float]], int]:
    request = BranchRequest(fmu, plan.parameter, plan.start, plan.stop, dict(plan.values), settle=plan.settle)
    t0 = time.perf_counter()
    sweep = run_sweep(request, plan.across, loads)
    seconds = time.perf_counter() - t0
    hopf = {float(r.branch.fixed[plan.across]): sorted(sp.p for sp in r.branch.special if sp.label == "HB")
            for r in sweep.runs}
    calls = sum(r.calls.get("f", 0) for r in sweep.runs)
    return seconds, hopf, calls


def run(fmu: Optional[Path] = None, loads: int = LOADS, budget: float = BUDGET) -> list[Row]:
    plan = PLANS[MODEL]
    fmu = fmu or benchmark_fmu(plan.model)
    values = sweep_values(plan.sweep[0], plan.sweep[1], loads)
    cont_seconds, hopf, calls = continuation_boundary(fmu, plan, values)
    grid = coarse_grid(plan)
    with tempfile.TemporaryDirectory() as tmp:
        fixed = {k: v for k, v in plan.values.items() if k != plan.across}
        t0 = time.perf_counter()
        runs = CoSimulationRuns(fmu, plan, Path(tmp), deadline=t0 + budget)
        found: dict[float, list[float]] = {load: [] for load in values}
        finished = []
        try:
            for load in values:
                point = {**fixed, plan.across: load}
                locate(lambda v: runs.classify({**point, plan.parameter: v}), grid, SPEED_TOL, found[load])
                finished.append(load)
        except BudgetExhausted:
            pass
        finally:
            runs.close()
        td_seconds = time.perf_counter() - t0
    matched, missed, extra, worst = 0, 0, 0, 0.0
    for load in finished:
        cont, td = hopf.get(load, []), found[load]
        print(f"{plan.across} = {load:g}: continuation HB {plan.parameter} = "
              f"{', '.join(f'{v:.4f}' for v in cont) or '-'}; time domain {', '.join(f'{v:.3f}' for v in td) or '-'}")
        for v in cont:
            if grid[0] <= v <= grid[-1] and td:
                d = min(abs(v - w) for w in td)
                if d < SPEED_TOL * 10:
                    matched += 1
                    worst = max(worst, d)
                    continue
            missed += 1
        extra += sum(1 for w in td if not any(abs(w - v) < SPEED_TOL * 10 for v in cont))
    n_runs = len(runs.runs)
    simulated = sum(r.t_end for r in runs.runs)
    undecided = sum(not r.decided for r in runs.runs)
    longest = max((r.t_end for r in runs.runs), default=0.0)
    near = sorted(runs.runs, key=lambda r: abs(r.rate))[: max(1, n_runs // 4)]
    near_seconds = sum(r.seconds for r in near)
    settle_share = sum(r.settle_seconds for r in runs.runs) / td_seconds
    ratio = td_seconds / cont_seconds
    complete = len(finished) == len(values)
    bound = "" if complete else (f"lower bound: the {budget:g} s budget ran out with {len(finished)} of "
                                 f"{len(values)} loads located, after {n_runs} runs")
    print(f"boundary: continuation {cont_seconds:.1f} s, time domain {td_seconds:.1f} s "
          f"({n_runs} runs, {simulated:.0f} s simulated): {ratio:.1f}x {bound}")
    label = f"{MODEL} boundary, {loads} loads of {plan.across} {plan.sweep[0]:g}..{plan.sweep[1]:g}"
    return [
        Row(f"{label}: continuation (run_sweep, {plan.parameter} {plan.start:g}..{plan.stop:g})",
            cont_seconds, "s", f"{sum(len(v) for v in hopf.values())} Hopf points, {calls} f calls; "
            f"{loads} loads instead of the plan's {plan.sweep[2]}"),
        Row(f"{label}: time domain, grid of {len(grid)} speeds + bisection to {SPEED_TOL:g} m/s (CS, CVODE rtol {RTOL:g})",
            td_seconds, "s", f"{n_runs} runs, {simulated:.0f} s simulated, longest {longest:g} s, "
            f"{undecided} undecided at {T_MAX:g} s; the quarter of runs nearest the boundary took "
            f"{near_seconds / td_seconds:.0%} of the time, settling (ME + Newton) {settle_share:.0%}"),
        Row(f"{label}: time domain / continuation time", ratio, "ratio", f"target >= 20{'; ' + bound if bound else ''}"),
        Row(f"{label}: max |time-domain boundary - continuation Hopf speed|", worst if matched else math.nan, "m/s",
            f"{matched} Hopf points bracketed, {missed} missed by the grid, {extra} changes without a Hopf point; "
            f"bracket {SPEED_TOL:g} m/s"),
    ]
