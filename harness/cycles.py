"""The limit cycles born at the Hopf points of an equilibrium branch (`fmubif cycles`): the
shimmy amplitude against speed.

Each Hopf point of a `fmubif continue` result (BRANCH_DIR/branch.json) starts a family of
periodic orbits, continued by `continuation.periodic` on the FMU the branch was computed
on (found by its recorded path, checked by its GUID), with the branch's fixed values as
start values and the branch's parameter as the one parameter. The arclength measures the
states in units of their nominal values. A family ends where its amplitude returns to zero
at a Hopf point (often the branch's other one), on the branch's parameter range, when its
corrector fails, or when its point budget is spent. A Hopf point where an earlier family
ended starts none unless it is asked for by name (`run_in_order`). Given more local jobs than
families, a family evaluates its collocation points on several FMU instances at once
(`Instances`).

Every family is written to cycles_<k>.json (k: the Hopf point's number on the branch) as
its points are found (at most every CHECKPOINT_SECONDS), atomically, marked `"finished":
false` with the checkpoint it can be resumed from until it has ended; `resume` continues
unfinished families from there and skips finished ones. cycles.png draws the amplitude of
one state against the parameter over the equilibrium branch (stable solid, unstable
dashed).
"""
from __future__ import annotations

import json
import math
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import asdict, dataclass, field, fields, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Optional, Sequence

import numpy as np

from continuation import Branch

from .analysis import warm_start_deviation
from .errors import (FmiCallError, FmuError, FmuFileNotFoundError, FmuWorkerError, NonFiniteError,
                     closest_names)
from .fmi.archive import check_fmu
from .fmi.fmu import Counters
from .fmi.isolation import IsolationOptions, open_system
from .parallel import Parallel, run_tasks
from .progress import progress_bar
from .results import json_default, save_figure, write_json_atomic, write_text_atomic
from .resume import load_finished

if TYPE_CHECKING:  # the solver's scipy imports only when a family is computed or drawn
    from continuation import CycleBranch, CycleOptions

BRANCH_FILE = "branch.json"
FIGURE = "cycles.png"
# A growing family's file is rewritten at most this often (`FamilyWriter`).
CHECKPOINT_SECONDS = 0.5
# A family ends at one of the branch's Hopf points when it locates a Hopf point this close
# (relative to the branch's parameter range; both are located to ~1e-8 of it).
SAME_HOPF = 1e-5


@dataclass(frozen=True)
class FamilyOptions:
    """How each family is discretised and how far it may go.

    points   point budget of a family (the Hopf point excluded); a family out of points
             can be resumed with a larger budget.
    ntst, ncol   mesh intervals and collocation points per interval. Stiff modes that the
             mesh does not resolve are recognised (their multipliers are flagged
             unresolved; the stability asks only that these modes decay), so the mesh need
             resolve the orbit and its slow modes only (the flexible gear: 20 intervals
             give its multipliers to ~1e-3, 40 to ~3e-5).
    steps    the largest arclength step is the parameter range / steps.
    """

    points: int = 200
    ntst: int = 20
    ncol: int = 4
    steps: float = 20.0

    def __post_init__(self) -> None:
        if self.points < 1:
            raise ValueError(f"--points {self.points}: a family needs at least 1 point")
        if self.ntst < 2 or not 1 <= self.ncol <= 7:
            raise ValueError(f"--ntst {self.ntst} --ncol {self.ncol}: need at least 2 intervals "
                             "and 1 to 7 collocation points")


@dataclass(frozen=True)
class Family:
    """One family to compute: from Hopf point k (1-based, as numbered on the branch)."""

    k: int
    fmu: Path
    fmu_record: Mapping[str, str]
    parameter: str
    fixed: Mapping[str, float]
    hopf_x: tuple[float, ...]
    hopf_p: float
    omega: float
    p_range: tuple[float, float]
    out: Path
    options: FamilyOptions = FamilyOptions()
    isolate: Optional[bool] = None
    isolation: IsolationOptions = IsolationOptions()
    instances: int = 1  # FMU instances that evaluate the family's collocation points in parallel


@dataclass
class BranchSource:
    """A branch.json read back, with the FMU it names (checked)."""

    path: Path
    doc: dict[str, Any]
    branch: Branch
    fmu: Path

    @property
    def hopf_points(self) -> list[Any]:
        return self.branch.special_of("HB")

    def plot_state(self, asked: Optional[str] = None) -> str:
        """The state whose amplitude cycles.png draws: `asked`, else the branch's plotted
        state where it is a state, else the first state."""
        names = self.branch.state_names
        if asked is not None:
            if asked not in names:
                hint = ", ".join(map(repr, closest_names(asked, names)))
                raise ValueError(f"--plot-state {asked!r}: not a state of the branch"
                                 + (f"; did you mean {hint}?" if hint else ""))
            return asked
        recorded = self.doc.get("plot_state")
        return recorded if recorded in names else names[0]


def read_branch(folder: Path, fmu: Optional[Path] = None) -> BranchSource:
    """BRANCH_DIR/branch.json and its FMU: the recorded path (relative to the current folder,
    else to the branch's folder) or `fmu`, whose GUID must be the recorded one."""
    path = Path(folder) / BRANCH_FILE
    if not path.is_file():
        raise FmuFileNotFoundError(path, "no such file: give the folder of a `fmubif continue` "
                                   "result (its branch.json)")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        branch = Branch.from_dict(doc)
        record = doc["fmu"]
        recorded, guid = Path(record["path"]), record["guid"]
    except (json.JSONDecodeError, ValueError, KeyError, TypeError) as exc:
        raise FmuError(path, f"not a fmubif.branch/1 document with an \"fmu\" record "
                       f"(path, guid): {exc}") from None
    if fmu is None:
        candidates = [recorded] if recorded.is_absolute() else [recorded, path.parent / recorded]
        fmu = next((c for c in candidates if c.exists()), None)
        if fmu is None:
            raise FmuFileNotFoundError(recorded, f"the FMU of {path} is not there (looked in "
                                       f"{', '.join(str(c) for c in candidates)}); give it "
                                       "with --fmu")
    found = check_fmu(fmu).guid
    if found != guid:
        raise FmuError(fmu, f"GUID {found} is not the {guid} of {path}: the FMU was rebuilt or "
                       "replaced since the branch was computed; continue the branch again")
    return BranchSource(path, doc, branch, Path(fmu))


def select_hopf(source: BranchSource, chosen: Sequence[int]) -> list[int]:
    """The Hopf points to start from, numbered 1, 2, ... along the branch: `chosen`, or all."""
    count = len(source.hopf_points)
    if count == 0:
        raise FmuError(source.path, "the branch has no Hopf point (HB): no limit cycles are born "
                       "on it")
    wrong = [k for k in chosen if not 1 <= k <= count]
    if wrong:
        raise ValueError(f"--hopf {wrong[0]}: the branch has Hopf points 1 to {count}")
    return sorted(set(chosen)) if chosen else list(range(1, count + 1))


def families(source: BranchSource, ks: Sequence[int], out: Path, options: FamilyOptions,
             isolate: Optional[bool] = None,
             isolation: IsolationOptions = IsolationOptions()) -> list[Family]:
    b = source.branch
    p = b.p
    return [Family(k=k, fmu=source.fmu, fmu_record=dict(source.doc["fmu"]), parameter=b.parameter,
                   fixed=dict(b.fixed), hopf_x=tuple(float(v) for v in hb.x), hopf_p=float(hb.p),
                   omega=float(hb.omega), p_range=(float(p.min()), float(p.max())), out=out,
                   options=options, isolate=isolate, isolation=isolation)
            for k, hb in ((k, source.hopf_points[k - 1]) for k in ks)]


def family_file(out: Path, k: int) -> Path:
    return Path(out) / f"cycles_{k}.json"


def settings(source: BranchSource, ks: Sequence[int], options: FamilyOptions,
             isolate: Optional[bool]) -> dict[str, Any]:
    """What determines the families, for the folder's manifest (the point budget may grow on
    --resume: a family out of points goes on)."""
    return {"branch": str(source.path.resolve()), "fmu": str(source.fmu.resolve()),
            "guid": source.doc["fmu"]["guid"], "hopf": list(ks), "ntst": options.ntst,
            "ncol": options.ncol, "steps": options.steps, "isolate": isolate}


# ---- one family ---------------------------------------------------------------------------

class Instances:
    """Several instances of one FMU as one System: `f_many` and `linearise_many` (f, f_x and
    f_p at many points, the bulk of a family's cost) split their points into contiguous
    runs, one per instance, evaluated in threads (an FMI call, in this process or through an
    isolated worker's pipe, releases the GIL: on 2 cores two instances of the gear take 0.55
    to 0.6 of the time of one, benchmarks/cycles.py); each instance warm-starts from its own
    last point, so the numbers are those of one instance to the FMU's noise (1e-13 relative
    on the gear). Everything else is the first instance's."""

    def __init__(self, systems: Sequence[Any]) -> None:
        self.systems = list(systems)
        self._pool = ThreadPoolExecutor(len(self.systems), thread_name_prefix="fmu-instance")

    def __getattr__(self, name: str) -> Any:
        systems = self.__dict__.get("systems")
        if not systems:  # not yet initialised
            raise AttributeError(name)
        return getattr(systems[0], name)

    @property
    def counters(self) -> Counters:
        return Counters(**{f.name: sum(getattr(s.counters, f.name) for s in self.systems)
                           for f in fields(Counters)})

    def f_many(self, X: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.concatenate(self._split(lambda s, rows: s.f_many(rows, p), X))

    def linearise_many(self, X: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, ...]:
        parts = self._split(lambda s, rows: s.linearise_many(rows, p), X)
        return tuple(np.concatenate([part[k] for part in parts]) for k in range(3))

    def _split(self, task: Any, X: np.ndarray) -> list[Any]:
        runs = [rows for rows in np.array_split(np.asarray(X, dtype=float), len(self.systems))
                if len(rows)]
        return [f.result() for f in [self._pool.submit(task, s, rows)
                                     for s, rows in zip(self.systems, runs)]]

    def close(self) -> None:
        """Wait for the running evaluations (before the instances are freed)."""
        self._pool.shutdown(wait=True)


def cycle_options(family: Family, nominals: np.ndarray, residual_floor: float) -> CycleOptions:
    """Steps scaled to the parameter range (the largest) and to the nominal states (the
    first ones, 5 % of them); the corrector's residual above the FMU's own noise; chord
    iterations, since an FMU's Jacobian at a collocation point costs a set of tangent passes
    or 2n evaluations (the gear's 25 times an evaluation) and a chord iteration one: up to
    20 of them, 10 before the step shrinks (measured on the gear: the chord from the last
    point's matrix contracts by 0.2 per iteration and needs 10 to 12 on long steps)."""
    from continuation import CYCLE_STEPS, CycleOptions

    lo, hi = family.p_range
    span = hi - lo
    o = family.options
    steps = replace(CYCLE_STEPS, ds=0.05, ds_min=1e-9 * max(span, 1.0),
                    ds_max=max(span / o.steps, 0.05), max_points=o.points,
                    newton_target_iter=10, max_newton_iter=20,
                    residual_tol=max(CYCLE_STEPS.residual_tol, 10.0 * residual_floor))
    return CycleOptions(parameter=family.parameter, p_min=lo, p_max=hi, steps=steps,
                        ntst=o.ntst, ncol=o.ncol, chord=True,
                        scales=tuple(float(v) for v in nominals))


def residual_floor(system: Any, x: np.ndarray, p: np.ndarray, period: float) -> float:
    """How exactly the collocation residual T f / nominal can vanish: the change of f (in
    nominals) when the FMU's inner solver warm-starts from elsewhere, times the period."""
    _, deviation = warm_start_deviation(system, x, p, (1e-3, 1e-2))
    return float(period * np.max(deviation / system.nominals, initial=0.0))


def family_document(family: Family, cycles: CycleBranch, options: CycleOptions,
                    calls: Mapping[str, int]) -> dict[str, Any]:
    """cycles_<k>.json: the family (schema fmubif.cycles/1), its FMU and Hopf point, whether
    it has ended, the continuation's options (a resumed family goes on with them) and the
    FMU calls of this run."""
    hopf = {"index": family.k, "p": family.hopf_p, "omega": family.omega}
    doc = cycles.to_dict()
    # the FMU is opened with the family's parameter alone, so the continuation knows none of
    # the branch's fixed values: they are the start values the FMU was given
    doc["fixed"] = {**{k: float(v) for k, v in family.fixed.items()}, **doc["fixed"]}
    return {**doc, "fmu": dict(family.fmu_record), "hopf": hopf,
            "finished": cycles.checkpoint is None, "options": asdict(options),
            "calls": dict(calls)}


def recorded_options(doc: Mapping[str, Any], points: int) -> CycleOptions:
    """The options a family was continued with, the point budget replaced."""
    from continuation import CYCLE_STEPS, CycleOptions

    given = dict(doc["options"])
    scales = given.pop("scales")
    if "steps" in given:
        steps = given.pop("steps")
    else:  # a record written before the steps were nested holds their fields flat
        steps = {name: given.pop(name) for name in asdict(CYCLE_STEPS) if name in given}
    return CycleOptions(**given, steps=replace(CYCLE_STEPS, **{**steps, "max_points": points}),
                        scales=None if scales is None else tuple(scales))


class FamilyWriter:
    """Writes a growing family's file: at its first point, then at most every CHECKPOINT_SECONDS
    (with its fsyncs a write costs 5-15 ms, several points of a small FMU's family), and
    at the end of the block whatever ends it, so that Ctrl-C keeps every point found and a
    crash at most the last CHECKPOINT_SECONDS of them. A point is kept as the family was
    when the continuation reported it (its later points and checkpoint are not mixed in)."""

    def __init__(self, path: Path,
                 document: Callable[["CycleBranch", dict[str, int]], dict[str, Any]],
                 calls: Callable[[], dict[str, int]], shown: Callable[["CycleBranch"], None]
                 ) -> None:
        self.path, self.document, self.calls, self.shown = path, document, calls, shown
        self.pending: Optional[tuple["CycleBranch", dict[str, int]]] = None
        self.written_at = -math.inf

    def point(self, cycles: "CycleBranch") -> None:
        # a shallow copy: points are not changed once reported, the checkpoint is replaced
        self.pending = (replace(cycles, points=list(cycles.points), special=list(cycles.special)),
                        self.calls())
        self.shown(cycles)
        if time.monotonic() - self.written_at >= CHECKPOINT_SECONDS:
            self.flush()

    def flush(self) -> None:
        if self.pending is None:
            return
        # compact while the family grows (json's C encoder: 0.01 s a point on the gear,
        # where the indented document of 48 points took 0.25 s); indented when it ends
        text = json.dumps(self.document(*self.pending), allow_nan=False, default=json_default)
        write_text_atomic(self.path, text + "\n", overwrite=True)
        self.pending, self.written_at = None, time.monotonic()

    def discard(self) -> None:
        """Forget the unwritten point: the finished family's document replaces it."""
        self.pending = None

    def __enter__(self) -> "FamilyWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.flush()


def run_family(family: Family, resume: bool = False, progress: bool = False) -> CycleBranch:
    """The family from its Hopf point, or with `resume` what is left of it in its file (a
    finished one is read back); written to its file as it grows (`FamilyWriter`)."""
    from continuation import CycleBranch, continue_cycles, resume_cycles

    path = family_file(family.out, family.k)
    earlier = load_finished(path) if resume else None
    if earlier is not None and earlier.get("finished"):
        return CycleBranch.from_dict(earlier)
    start = {**family.fixed, family.parameter: family.hopf_p}
    with ExitStack() as stack:
        opened = [stack.enter_context(open_system(family.fmu, [family.parameter], start,
                                                  isolate=family.isolate,
                                                  options=family.isolation))
                  for _ in range(family.instances)]
        system = opened[0]
        if len(opened) > 1:
            system = Instances(opened)
            stack.callback(system.close)  # first on exit: no evaluation outlives its instance
        x, p = np.array(family.hopf_x), np.array([family.hopf_p])
        if earlier is None:
            floor = residual_floor(system, x, p, 2 * np.pi / family.omega)
            options = cycle_options(family, system.nominals, floor)
        else:
            options = recorded_options(earlier, family.options.points)
        where = f"{family.parameter} = {family.hopf_p:.6g}"
        bar = progress_bar(progress, total=family.options.points + 1, unit="point", leave=False,
                           desc=f"cycles from HB {family.k} ({where})")

        def document(cycles: CycleBranch, calls: dict[str, int]) -> dict[str, Any]:
            return family_document(family, cycles, options, calls)

        def shown(cycles: CycleBranch) -> None:
            bar.n = len(cycles.points)
            bar.refresh()

        writer = FamilyWriter(path, document, system.counters.as_dict, shown)
        with bar, writer:
            if earlier is not None:
                cycles = resume_cycles(system, CycleBranch.from_dict(earlier), options,
                                       on_point=writer.point)
            else:
                cycles = continue_cycles(system, x, p, family.omega, options,
                                         on_point=writer.point)
            writer.discard()
        doc = document(cycles, system.counters.as_dict())
        write_json_atomic(path, doc, overwrite=True)
    cycles.fixed = doc["fixed"]
    return cycles


def family_task(family: Family, resume: bool = False,
                progress: bool = False) -> CycleBranch | dict[str, str]:
    """One family in whichever process runs it; an FMU failure comes back as {"error": message}
    so that the other families go on."""
    try:
        return run_family(family, resume, progress)
    except (FmiCallError, NonFiniteError, FmuWorkerError) as exc:
        return {"error": str(exc)}


@dataclass
class CyclesRun:
    """The families (by Hopf point number), the Hopf points whose family failed, those that
    started none because an earlier family ended there (Hopf point -> that family), and how
    many families were computed (not read back finished)."""

    families: dict[int, CycleBranch] = field(default_factory=dict)
    failed: dict[int, str] = field(default_factory=dict)
    shared: dict[int, int] = field(default_factory=dict)
    computed: int = 0


def run_cycles(todo: Sequence[Family], resume: bool = False, parallel: Parallel = Parallel(),
               progress: bool = False) -> CyclesRun:
    """Every family of `todo`, in this process or in parallel (each opens its own FMU); with
    more local jobs than families, each family spreads its points over jobs // families FMU
    instances of its own."""
    result = CyclesRun()
    if parallel.scheduler is None and todo:
        todo = [replace(family, instances=max(1, parallel.jobs // len(todo))) for family in todo]
    # as run_tasks: a single family, or one job, runs here and shows its points' progress
    one_by_one = parallel.scheduler is None and (parallel.jobs == 1 or len(todo) == 1)

    def done(i: int, outcome: CycleBranch | dict[str, str]) -> None:
        if isinstance(outcome, dict):
            result.failed[todo[i].k] = outcome["error"]
        else:
            result.families[todo[i].k] = outcome

    run_tasks(partial(family_task, resume=resume, progress=progress and one_by_one), list(todo),
              done, parallel, progress and not one_by_one, description="families of cycles")
    return result


def run_in_order(source: BranchSource, ks: Sequence[int], out: Path, options: FamilyOptions,
                 resume: bool = False, parallel: Parallel = Parallel(), progress: bool = False,
                 isolate: Optional[bool] = None,
                 isolation: IsolationOptions = IsolationOptions(),
                 skip_shared: bool = True) -> CyclesRun:
    """The families of the Hopf points `ks` one after another, each spread over every local
    job (`run_cycles`). With `skip_shared`, a Hopf point where an earlier family ended (its
    amplitude back to zero there, at the Hopf point located to SAME_HOPF of the branch's
    range) starts none, since it would retrace the same orbits backwards: it goes to
    `shared` (on the gear at 20 kN, the second family would cost as long as the first)."""
    hopf = source.hopf_points
    span = float(np.ptp(source.branch.p)) or 1.0
    result = CyclesRun()
    for k in ks:
        if k in result.shared:
            continue
        result.computed += not (resume and family_file(out, k).exists())
        run = run_cycles(families(source, [k], out, options, isolate, isolation), resume=resume,
                         parallel=parallel, progress=progress)
        result.failed.update(run.failed)
        if k not in run.families:
            continue
        result.families[k] = run.families[k]
        for sp in run.families[k].special[1:] if skip_shared else ():  # [0]: its own HB
            result.shared.update({j: k for j in ks if j > k and sp.label == "HB"
                                  and abs(sp.p - hopf[j - 1].p) <= SAME_HOPF * span})
    return result


# ---- the figure ------------------------------------------------------------------------------

def write_figure(source: BranchSource, cycles: Mapping[int, CycleBranch], state: str,
                 out: Path, overwrite: bool = False) -> list[Path]:
    """cycles.png (`plots.cycles_figure`) of the families in `out`."""
    from .plots import cycles_figure

    figure = cycles_figure(source.branch, cycles, state, source.doc.get("units") or {})
    return save_figure(figure, Path(out) / FIGURE, overwrite)


def ended_early(cycles: CycleBranch) -> bool:
    """A family that failed or ran out of points (not one that reached a Hopf point or a bound)."""
    return not cycles.success or cycles.checkpoint is not None


def describe(k: int, cycles: CycleBranch) -> str:
    """One line on a family, for people."""
    ends = ", ".join(f"{sp.label} at {cycles.parameter} = {sp.p:.8g}" for sp in cycles.special
                     if sp.label != "HB")
    stable = int(np.count_nonzero(cycles.stable))
    return (f"HB {k}: {len(cycles.points)} points ({stable} stable), {cycles.message}"
            + (f"; {ends}" if ends else ""))
