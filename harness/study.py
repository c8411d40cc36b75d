"""`fmubif study`: the paper's analysis on an embedded model with its defaults.

Phases, each written before the next starts: the one-parameter branch (the paper's Fig. 6),
the quasi-2-parameter sweep (its Fig. 7a), the Hopf curves through the sweep's Hopf points
(the true stability boundary, closed through its nose), the limit cycles born at the Hopf
points (the shimmy amplitude: the branch's families, drawn above its equilibria in Fig. 6,
or with `cycles="all"` every sweep branch's too, and their amplitude map), the time-domain
grid and the runs placed either side of the curves (`harness.study_boundary`), marked s/u/m
on the boundary the curves enclose, shaded (its Fig. 7b), on request a second model's sweep
and curves set beside the first's (`harness.study_second`), then report.md with the Hopf
table, the cycles, the agreement of the runs with the continuation and with the curves, the
two boundaries' differences, and the cost of every phase. Branches, families and runs go in
parallel with `Parallel`; an interrupted study resumes (`resume=True`) from the pieces it
finished.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Optional, Sequence

from . import plots
from .analysis import (BranchRequest, BranchRun, branch_from_record, branch_settings, hopf_table,
                       no_hopf_reason, run_branch, run_sweep, sweep_values, variable_units,
                       write_branch, write_sweep)
from .cycles import FamilyOptions
from .fmi.embedded import DEFAULT_MODEL, embedded_fmu
from .parallel import Parallel
from .results import write_json_atomic, write_text_atomic
from .resume import prepare_folder
from .settle import SettleOptions
from .study_boundary import BOUNDARY_FILE, BoundaryRuns, boundary_section, run_boundary
from .study_cycles import CYCLES, StudyCycles, cycles_table, run_study_cycles
from .study_second import (COMPARE_FILE, SECOND_FOLDER, compare_boundaries, compare_section,
                           second_fmu)
from .verify import (VerifyOptions, VerifyRequest, agreement_table, compare, run_verify,
                     verify_document, write_verify)

if TYPE_CHECKING:
    from continuation import Branch

Range = tuple[float, float, int]  # LO, HI, N
L1_MEANING = (
    "l1 is the first Lyapunov coefficient for the critical eigenvector normalised to |q| = 1 in "
    "the FMU's own units. Its sign is the criticality (negative: supercritical, a small stable "
    "cycle grows from the Hopf point; positive: subcritical, a jump); 'degenerate' when its "
    "error bound does not exclude zero. Its magnitude depends on how the states are scaled and "
    "on the smallest nonlinearity at the equilibrium: a damper whose |w| is smoothed over w0 "
    "gives l1 ~ 1/w0 (docs/damper_smoothing.md), so it does not measure how large the "
    "oscillation gets; the limit cycles do.")
CODIM2 = {"GH": "generalised Hopf: l1 = 0, the criticality changes", "BT": "Bogdanov-Takens",
          "ZH": "zero-Hopf", "HH": "double Hopf"}
# The curves phase's index, written after its curves: the curve files, the Hopf points that
# started none, and how far the sweep's Hopf points lie from the curves
CURVES_FILE, CURVES_SCHEMA = "hopf_curves.json", "fmubif.hopf_curves/1"
MARGIN = 0.02  # runs nearer the boundary than this (relative, in the parameter) may be 'm'


@dataclass(frozen=True)
class StudyPlan:
    """The defaults of one embedded model: branch, sweep over `across`, time-domain grid."""

    model: str
    parameter: str
    start: float
    stop: float
    across: str
    sweep: Range
    grid: tuple[Range, Range]  # (parameter, across) values of the time-domain runs
    values: Mapping[str, float] = field(default_factory=dict)
    plot_state: str = "norm"
    settle: SettleOptions = SettleOptions()  # where each branch starts (the sweep's too)
    verify: VerifyOptions = VerifyOptions()
    hopf_curves: bool = True  # the sweep's Hopf points continued in two parameters (Fig. 7b)
    cycles: str = "branch"  # limit cycles of: "none", "branch" (the one branch), "all"
    cycle_options: FamilyOptions = FamilyOptions()
    # runs either side of the curves: at this many levels of `across`, each crossing of a
    # curve gets a run boundary_margin (relative) below and above it in `parameter`; 0: none
    boundary_runs: int = 3
    boundary_margin: float = MARGIN
    # another FMU with the same parameters (an embedded model's name or a path), whose sweep
    # and curves are set beside these; second_values: its settings that differ from `values`
    second_model: Optional[str] = None
    second_values: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.cycles not in CYCLES:
            raise ValueError(f"cycles {self.cycles!r}: choose from {', '.join(CYCLES)}")
        if isinstance(self.boundary_runs, bool) or not isinstance(self.boundary_runs, int) \
                or self.boundary_runs < 0:
            raise ValueError(f"boundary_runs must be a whole number of levels (0: none), got "
                             f"{self.boundary_runs!r}")
        if not 0 < self.boundary_margin < 0.5:
            raise ValueError(f"boundary_margin must be a fraction in (0, 0.5), got "
                             f"{self.boundary_margin!r}")
        if self.second_values and not self.second_model:
            raise ValueError("second_values without a second_model to set them on")
        if self.second_model and not self.hopf_curves:
            raise ValueError(f"second_model {self.second_model!r}: the boundaries compared are "
                             "Hopf curves, so hopf_curves must be on")


# TrailingWheel's Hopf points in (V, c) have a closed form (docs/trailing_wheel.md); its
# runs fit rates to about 0.005 1/s, and 2 % from a Hopf point |Re(lambda)| is >= 0.036 1/s
# over this plan's range, hence rate_tol = 0.01; 2 s of touchdown suffice for Newton.
PLANS = {
    "TrailingWheel": StudyPlan(
        model="TrailingWheel", parameter="V", start=1.0, stop=80.0, across="c",
        sweep=(4.0, 10.0, 7), grid=((3.0, 63.0, 6), (4.0, 10.0, 5)), values={"c3": 1.0},
        plot_state="psi", verify=VerifyOptions(output="psi", t_end=3.0, rate_tol=0.01,
                                                settle=SettleOptions(t_max=2.0))),
    # The paper's case: leaking shimmy damper, the branch at Fz = 20 kN, 10 loads, 30 runs.
    # Shimmy grows at up to ~20 1/s and saturates on the limit cycle within a second, so the
    # runs are short (0.6 s: 6 to 12 shimmy periods); the perturbation (1e-4 of the nominals,
    # 1e-6 rad of steering) sits four decades above the equilibrium's noise (~1e-10 rad, the
    # FMU's constraint tolerance). The flexible gear's structural modes (30-60 Hz, 1.5-3.5 %
    # damping) make its simulation cost 1-3 s per simulated second on Co-Simulation (5-10 s on
    # Model Exchange through the Python integrator), and its start values are
    # the static equilibrium at rest under 20 kN, from which Newton alone reaches every grid
    # point's equilibrium in 5-20 steps: no touchdown simulation (t_max = 0), Newton only,
    # for the runs and for the branches (whose start at V = 1 m/s, lightly damped with the
    # tire's relaxation length 0.4 m, took 10-18 s of touchdown at loads other than 20 kN,
    # against ~1 s for the continuation itself).
    "NoseGear": StudyPlan(
        model="NoseGear", parameter="V", start=1.0, stop=80.0, across="Fz",
        sweep=(5000.0, 40000.0, 10), grid=((5.0, 80.0, 6), (5000.0, 40000.0, 5)),
        values={"Fz": 20000.0, "damper_scale": 0.03}, plot_state="steering_angle",
        settle=SettleOptions(t_max=0.0),
        verify=VerifyOptions(output="steering_angle", t_end=0.6, amplitude=1e-4, samples=1200,
                             settle=SettleOptions(t_max=0.0))),
}


def plan_with(plan: StudyPlan, sweep: Optional[Range] = None,
              grid: Optional[tuple[Range, Range]] = None) -> StudyPlan:
    """The plan with another sweep or grid (a reduced study, a finer one)."""
    return replace(plan, sweep=sweep or plan.sweep, grid=grid or plan.grid)


@dataclass
class Phase:
    """What one phase cost in this invocation (wall seconds) and in total (its tasks)."""

    name: str
    wall: float
    task_seconds: float
    calls: dict[str, int]
    computed: int
    resumed: int


def _sum_calls(calls: Sequence[Mapping[str, int]]) -> dict[str, int]:
    total: dict[str, int] = {}
    for c in calls:
        for k, v in c.items():
            total[k] = total.get(k, 0) + v
    return total


def _branch_phase(plan: StudyPlan, request: BranchRequest, out: Path, resume: bool,
                  overwrite: bool, progress: bool) -> tuple[BranchRun, bool]:
    """The one-parameter branch; timing.json is written last, so it marks a finished phase."""
    if resume and (out / "timing.json").exists():
        doc = json.loads((out / "branch.json").read_text(encoding="utf-8"))
        timing = json.loads((out / "timing.json").read_text(encoding="utf-8"))
        return branch_from_record({**doc, "timing": timing}), True
    run = run_branch(request, progress=progress)
    write_branch(run, out, y=plan.plot_state, overwrite=overwrite or resume)
    return run, False


def run_study(out: Path, model: str = DEFAULT_MODEL, progress: bool = True,
              overwrite: bool = False, parallel: Parallel = Parallel(), resume: bool = False,
              plan: Optional[StudyPlan] = None, fmu: Optional[Path] = None) -> Path:
    """Run every phase of the study into `out`; returns the path of report.md. `fmu`: the
    FMU studied (default: the embedded one named `plan.model`), e.g. from a study file."""
    plan = plan or PLANS[model]
    fmu = Path(fmu) if fmu is not None else embedded_fmu(plan.model)
    request = BranchRequest(fmu=fmu, parameter=plan.parameter, start=plan.start, stop=plan.stop,
                            values=dict(plan.values), settle=plan.settle)
    (glo, ghi, gn), (alo, ahi, an) = plan.grid
    verify_request = VerifyRequest(
        fmu, ((plan.parameter, tuple(sweep_values(glo, ghi, gn))),
              (plan.across, tuple(sweep_values(alo, ahi, an)))),
        {k: v for k, v in plan.values.items() if k != plan.across}, plan.verify)
    second = _second_request(plan, request)
    settings = {"plan": asdict(plan), **branch_settings(request)}
    if second is not None:  # the second FMU by path and GUID too
        settings["second"] = branch_settings(second)
    prepare_folder(out, "study", settings, resume, overwrite)
    final = overwrite or resume  # the documents built from the pieces are redone on resume

    t0 = time.perf_counter()
    branch_run, branch_resumed = _branch_phase(plan, request, out, resume, overwrite, progress)
    t1 = time.perf_counter()
    sweep = run_sweep(request, plan.across, sweep_values(*plan.sweep), progress=progress, out=out,
                      overwrite=overwrite, parallel=parallel, resume=resume)
    write_sweep(sweep, out, overwrite=final)
    t_sweep = time.perf_counter()
    curves, no_curve, on, curves_resumed = _curves_phase(plan, request, sweep, out, final,
                                                         parallel.jobs, resume)
    t_curves = time.perf_counter()
    found = run_study_cycles(plan.cycles, out, fmu, plan.across, plan.cycle_options, parallel,
                             resume, progress)
    if found.count:
        plots.draw_all(out, names=["branch", "amplitude_map"], overwrite=True)  # with the cycles
    t2 = time.perf_counter()
    grid = run_verify(verify_request, progress=progress, out=out, overwrite=overwrite,
                      parallel=parallel, resume=resume)
    write_verify(grid, out, overwrite=final)
    t3 = time.perf_counter()
    beside = _boundary_phase(plan, fmu, curves, out, parallel, resume, overwrite, progress, final)
    plots.draw_all(out, names=["boundary"], overwrite=True)  # Fig. 7b now with the s/u/m runs
    t4 = time.perf_counter()
    compared = (_second_phase(plan, second, curves, out, parallel, resume, overwrite, progress,
                              final) if second is not None else None)
    if compared is None and overwrite:  # an earlier study's comparison is not this one's
        (out / COMPARE_FILE).unlink(missing_ok=True)
    t5 = time.perf_counter()

    phases = [
        Phase(f"one branch (settle {branch_run.seconds.get('settle', 0.0):.3g} s)", t1 - t0,
              branch_run.seconds.get("total", 0.0), branch_run.calls, int(not branch_resumed),
              int(branch_resumed)),
        Phase(f"sweep of {len(sweep.runs)} branches", t_sweep - t1,
              sum(r.seconds.get("total", 0.0) for r in sweep.runs), _sum_calls([r.calls for r in sweep.runs]),
              len(sweep.runs) + len(sweep.failed) - len(sweep.resumed), len(sweep.resumed)),
        Phase(f"Hopf curves ({len(curves)})", t_curves - t_sweep, t_curves - t_sweep, {},
              0 if curves_resumed else len(curves), len(curves) if curves_resumed else 0),
        Phase(f"limit cycles ({_families(found.count)})", t2 - t_curves,
              sum(f.diagnostics.get("seconds", 0.0) for f in found.families()),
              {}, found.computed, found.count - found.computed),
        Phase(f"time-domain grid of {len(grid.runs)} runs", t3 - t2,
              sum(r["seconds"] for r in grid.runs), _sum_calls([r["calls"] for r in grid.runs]),
              len(grid.runs) + len(grid.failed) - len(grid.resumed), len(grid.resumed)),
    ]
    if beside is not None:
        phases.append(Phase(f"runs beside the curves ({len(beside.doc['runs'])})", t4 - t3,
                            sum(r["seconds"] for r in beside.doc["runs"]), _sum_calls(beside.calls),
                            beside.computed, beside.resumed))
    if compared is not None:
        phases.append(Phase(f"second model: {compared[1]['branches']} branches, "
                            f"{compared[1]['curves']} Hopf curve(s)", t5 - t4, t5 - t4, {},
                            compared[1]["computed"], compared[1]["resumed"]))
    sweep_doc = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    comparisons = compare(verify_document(grid), sweep_doc) if sweep.runs else []
    report = _report(plan, fmu, branch_run, sweep, (curves, no_curve, on), found, grid, comparisons,
                     phases, parallel, beside, compared)
    return write_text_atomic(out / "report.md", report, overwrite=final)


def _curves_phase(plan: StudyPlan, request: BranchRequest, sweep, out: Path, final: bool,
                  jobs: int = 1, resume: bool = False
                  ) -> tuple[list, list[dict], list[dict], bool]:
    """The sweep's Hopf points continued as curves in (parameter, across) within the plan's
    box (with 2 jobs, the two halves of a curve at once), written as hopf_curve_<k>.json
    (Fig. 7b is drawn from them), how far each sweep Hopf point lies from them
    (`hopf_curves.on_curves`), and whether they were read back: with `resume`, the curves of
    an earlier run whose phase finished (its CURVES_FILE, written last, says so); none unless
    asked."""
    if not plan.hopf_curves or not sweep.runs:
        return [], [], [], False
    from continuation import HopfCurve

    from .hopf_curves import CurveRequest, hopf_curves, on_curves, write_hopf_curves

    if resume and (out / CURVES_FILE).exists():
        done = json.loads((out / CURVES_FILE).read_text(encoding="utf-8"))
        curves = [HopfCurve.from_dict(json.loads((out / name).read_text(encoding="utf-8")))
                  for name in done["files"]]
        return curves, done["no_curve"], done["on_curves"], True
    (out / CURVES_FILE).unlink(missing_ok=True)  # an earlier run's, until these are written
    lo, hi, _ = plan.sweep
    bounds = ((min(plan.start, plan.stop), max(plan.start, plan.stop)), (lo, hi))
    curves, no_curve = hopf_curves(request, sweep, CurveRequest(bounds=bounds), jobs=jobs)
    sweep_doc = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    written = write_hopf_curves(curves, sweep_doc, out, overwrite=final)
    on = on_curves(request, sweep, curves, bounds, jobs)
    write_json_atomic(out / CURVES_FILE, {
        "schema": CURVES_SCHEMA, "files": [p.name for p in written if p.suffix == ".json"],
        "no_curve": no_curve, "on_curves": on}, overwrite=final)
    return curves, no_curve, on, False


def _boundary_phase(plan: StudyPlan, fmu: Path, curves: Sequence, out: Path, parallel: Parallel,
                    resume: bool, overwrite: bool, progress: bool, final: bool
                    ) -> Optional[BoundaryRuns]:
    """The runs either side of the curves, into boundary_runs.json; None when the plan asks
    for none or there are no curves to place them by (an earlier study's file is removed
    then, which would otherwise be drawn on this one's figure)."""
    if not plan.hopf_curves or not plan.boundary_runs or not curves:
        if overwrite:
            (out / BOUNDARY_FILE).unlink(missing_ok=True)
        return None
    sweep_doc = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    beside = run_boundary(sweep_doc, [c.to_dict() for c in curves], plan.boundary_runs,
                          plan.boundary_margin, fmu,
                          {k: v for k, v in plan.values.items() if k != plan.across},
                          plan.verify, out, parallel, resume, overwrite, progress)
    write_json_atomic(out / BOUNDARY_FILE, beside.doc, overwrite=final)
    return beside


def _second_request(plan: StudyPlan, request: BranchRequest) -> Optional[BranchRequest]:
    """The second model's branches: the first's request on its FMU, with its own values, each
    settling by Newton first and a time simulation where Newton fails: the plan's settling
    is tuned to the first model (the gear's Newton alone), and NoseGearModes10 at 5 kN needs
    the simulation (60 s of it)."""
    if not plan.second_model:
        return None
    return replace(request, fmu=second_fmu(plan.second_model),
                   values={**request.values, **plan.second_values}, settle=SettleOptions())


def _second_label(plan: StudyPlan) -> str:
    """The second model's name, with the settings in which it differs from the first."""
    name = Path(plan.second_model).stem if plan.second_model else ""
    changed = ", ".join(f"{k} = {v:g}" for k, v in plan.second_values.items()
                        if plan.values.get(k) != v)
    return f"{name} ({changed})" if changed else name


def _second_phase(plan: StudyPlan, second: BranchRequest, curves: Sequence, out: Path,
                  parallel: Parallel, resume: bool, overwrite: bool, progress: bool,
                  final: bool) -> tuple[dict, dict]:
    """The second model's sweep and Hopf curves in out/second/ (the same plan and box), and
    boundary_compare.json and its figure: the document and what the phase found."""
    folder = out / SECOND_FOLDER
    sweep = run_sweep(second, plan.across, sweep_values(*plan.sweep), progress=progress,
                      out=folder, overwrite=overwrite, parallel=parallel, resume=resume)
    notes = [f"no branch at {plan.across} = {f[plan.across]:g}: {f['error']}" for f in sweep.failed]
    notes += [f"the branch at {plan.across} = {r.branch.fixed[plan.across]:g} stopped early: "
              f"{r.branch.message}" for r in sweep.runs if not r.branch.success]
    second_curves: list = []
    if sweep.runs:
        write_sweep(sweep, folder, overwrite=final)
        second_curves, no_curve, _, _ = _curves_phase(plan, second, sweep, folder, final,
                                                      parallel.jobs, resume)
        notes += [f"no curve from {plan.parameter} = {f[plan.parameter]:g}, {plan.across} = "
                  f"{f[plan.across]:g}: {f['error']}" for f in no_curve]
        notes += [f"curve {k}: {c.message}" for k, c in enumerate(second_curves, 1)]
    lo, hi, _ = plan.sweep
    box = ((min(plan.start, plan.stop), max(plan.start, plan.stop)), (lo, hi))
    doc = compare_boundaries([c.to_dict() for c in curves], [c.to_dict() for c in second_curves],
                             plan.parameter, plan.across, box, (plan.model, _second_label(plan)))
    write_json_atomic(out / COMPARE_FILE, doc, overwrite=final)
    plots.draw_all(out, names=["boundary_compare"], overwrite=True)
    return doc, {"fmu": str(second.fmu), "branches": len(sweep.runs), "curves": len(second_curves),
                 "notes": notes, "resumed": len(sweep.resumed),
                 "computed": len(sweep.runs) + len(sweep.failed) - len(sweep.resumed)}


def _curves_section(plan: StudyPlan, curves: Sequence, no_curve: Sequence[dict],
                    on: Sequence[dict], branches: Sequence[Branch]) -> list[str]:
    """The report's Hopf curves: how each runs, its turning points in the load (TP: the
    lightest or heaviest load on the curve, the nose of the unstable region), its
    codimension-2 points, and how far the sweep's Hopf points lie from the curves; where the
    sweep's `branches` have no Hopf point, why there are none."""
    if not plan.hopf_curves:
        return []
    lines = [f"## Hopf curves in ({plan.parameter}, {plan.across}): {len(curves)}", "",
             "The true stability boundary: the sweep's Hopf points continued in both parameters; "
             "the boundary figure shades the region they enclose.", ""]
    if not any(b.special_of("HB") for b in branches):
        lines.append(f"- none: {no_hopf_reason(branches)}")
    for k, curve in enumerate(curves, 1):
        lines.append(f"- curve {k}: {len(curve.points)} points, {curve.message}")
    for k, curve in enumerate(curves, 1):
        for pt, kind in curve.turning_points():
            lines.append(f"- **{kind} {plan.across} on curve {k}: {plan.across} = "
                         f"{pt.params[plan.across]:.6g} at {plan.parameter} = "
                         f"{pt.params[plan.parameter]:.6g}** (TP; the nose of the region when "
                         "the unstable side is beyond it)")
    for k, curve in enumerate(curves, 1):
        for pt in curve.points:
            if pt.label in CODIM2:
                lines.append(f"- {pt.label} ({CODIM2[pt.label]}) on curve {k} at "
                             f"{plan.parameter} = {pt.params[plan.parameter]:.6g}, {plan.across} = "
                             f"{pt.params[plan.across]:.6g}")
    if curves and not any(pt.label in CODIM2 for c in curves for pt in c.points):
        lines.append("- no codimension-2 point (GH, BT, ZH, HH) on the curves")
    lines += [f"- no curve from {plan.parameter} = {f[plan.parameter]:g}, {plan.across} = "
              f"{f[plan.across]:g}: {f['error']}" for f in no_curve]
    distances = [r["distance"] for r in on if r["distance"] is not None]
    if distances:
        lines.append(f"- the sweep's {len(on)} Hopf points lie on the curves within "
                     f"{max(distances):.2g} of the {plan.parameter} range (each against the curve's "
                     "own crossing of its level, corrected on the Hopf defining system)")
    lines += [f"- the Hopf point at {plan.parameter} = {r[plan.parameter]:.6g}, {plan.across} = "
              f"{r[plan.across]:g} is on no curve" + (f" ({r['error']})" if r.get("error") else "")
              for r in on if r["distance"] is None]
    return lines + [""]


def _families(count: int) -> str:
    return f"{count} famil{'y' if count == 1 else 'ies'}"


def _cycles_section(plan: StudyPlan, branch_run: BranchRun, found: StudyCycles) -> list[str]:
    """The report's limit cycles: the branch's families, the amplitude map, what failed."""
    if plan.cycles == "none":
        return []
    state = plan.plot_state if plan.plot_state != "norm" else branch_run.branch.state_names[0]
    units = variable_units(branch_run.fmu["path"], [state])
    lines = [f"## Limit cycles ({_families(found.count)})", ""]
    if found.branch:
        lines += ["Born at the branch's Hopf points, drawn above its equilibria in the branch "
                  "figure (largest and smallest value over each orbit).", "",
                  cycles_table(found.branch, state, units, found.shared), ""]
    elif not branch_run.branch.special_of("HB"):
        lines += [f"The branch has no family of cycles: {no_hopf_reason([branch_run.branch])}.",
                  ""]
    else:
        lines += ["The branch has no family of cycles (none computed).", ""]
    if found.sweep:
        lines += [f"Every branch of the sweep: "
                  f"{_families(sum(len(f) for f in found.sweep.values()))}; amplitude of {state} "
                  f"over ({plan.parameter}, {plan.across}):", "",
                  "![amplitude map](amplitude_map.png)", ""]
    for level, k, error in found.failed:
        at = "the branch" if level is None else f"{plan.across} = {level:g}"
        lines.append(f"- no family from HB {k} of {at}: {error}")
    return lines + ([""] if found.failed else [])


def _report(plan: StudyPlan, fmu: Path, branch_run: BranchRun, sweep, curves, found: StudyCycles,
            grid, comparisons, phases: Sequence[Phase], parallel: Parallel,
            beside: Optional[BoundaryRuns], compared: Optional[tuple[dict, dict]]) -> str:
    fixed = ", ".join(f"{k} = {v:g}" for k, v in plan.values.items()) or "model defaults"
    # an FMU rebuilt while the study ran would mix two models' results
    guids = sorted({branch_run.fmu["guid"], *(r.fmu["guid"] for r in sweep.runs),
                    *(r["fmu"]["guid"] for r in grid.runs)})
    mixed = ([f"**Warning: the FMU changed while the study ran (GUIDs {', '.join(guids)}); "
              "run it again with --overwrite.**", ""] if len(guids) > 1 else [])
    decisive = [c for c in comparisons if c.distance > MARGIN]
    verdicts = {v: sum(r["verdict"] == v for r in grid.runs) for v in "sum"}
    on_cs = sum(r.get("interface") == "CoSimulation" for r in grid.runs)
    workers = (f"Dask scheduler {parallel.scheduler}" if parallel.scheduler
               else f"{parallel.jobs} worker process(es)" if parallel.jobs > 1 else "one process")
    lo, hi, n = plan.sweep
    return "\n".join([
        f"# Stability study of {plan.model}",
        "",
        f"FMU: `{fmu}` (GUID {branch_run.fmu['guid']}); fixed: {fixed}.",
        "",
        *mixed,
        f"## Branch in {plan.parameter} from {plan.start:g} to {plan.stop:g}",
        "",
        "![branch](branch.png)",
        "",
        hopf_table([branch_run.branch]),
        "",
        L1_MEANING + ("" if plan.cycles != "none" else " (`--cycles branch` computes them.)"),
        "",
        f"Ended: {branch_run.branch.message}.",
        "",
        f"## Quasi-2-parameter sweep: {n} branches, {plan.across} from {lo:g} to {hi:g}",
        "",
        "![sweep](sweep.png)",
        "",
        hopf_table([r.branch for r in sweep.runs], across=plan.across),
        "",
        *[f"- no branch at {plan.across} = {f[plan.across]:g}: {f['error']}" for f in sweep.failed],
        "",
        *_curves_section(plan, *curves, [r.branch for r in sweep.runs]),
        *_cycles_section(plan, branch_run, found),
        f"## Time-domain verification: {len(grid.runs)} runs",
        "",
        "![boundary](boundary.png)",
        "",
        f"Verdicts: {verdicts['s']} stable, {verdicts['u']} unstable, {verdicts['m']} marginal. "
        f"Of the {len(decisive)} runs farther than {MARGIN:.0%} from the boundary, "
        f"{sum(c.agrees for c in decisive)} agree with the continuation's stability. "
        f"{on_cs} runs were integrated by the FMU itself (Co-Simulation), "
        f"{len(grid.runs) - on_cs} by fmubif on Model Exchange.",
        "",
        agreement_table(comparisons, MARGIN),
        "",
        *["- no run at " + ", ".join(f"{k} = {f[k]:g}" for k, _ in grid.request.axes) + f": {f['error']}"
          for f in grid.failed],
        "",
        *boundary_section(beside.doc if beside is not None else None),
        *(compare_section(*compared) if compared is not None else []),
        "## Cost",
        "",
        f"Work ran in {workers}. Wall seconds are this invocation's; task seconds add up every "
        "branch or run, including those finished by an earlier, interrupted invocation.",
        "",
        "| phase | wall s | task s | computed | resumed | calls |",
        "|---|---|---|---|---|---|",
        *[f"| {p.name} | {p.wall:.3g} | {p.task_seconds:.3g} | {p.computed} | {p.resumed} | "
          + ", ".join(f"{k} {v}" for k, v in sorted(p.calls.items()) if v) + " |" for p in phases],
        "",
    ])
