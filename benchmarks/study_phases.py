"""`python -m benchmarks.study_phases FOLDER [--phase curves|grid|boundary] [--jobs N]
[--profile FILE]`: one phase of the default gear study again, from a finished study folder
(its branches are read back, so the phase starts as in the study), with its wall and CPU
seconds (this process and its worker processes) and, with --profile, cProfile's statistics
of this process (with --jobs 1 the whole phase runs in it).

Works in a copy of FOLDER (the study's files are not touched) and prints one JSON line with
the seconds and the phase's answers (the nose, the curves' lengths, the verdicts), so two
versions of the code can be set side by side on one machine.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import resource
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from harness.analysis import BranchRequest, run_sweep, sweep_values
from harness.fmi.embedded import embedded_fmu
from harness.parallel import Parallel
from harness.study import PLANS, StudyPlan, _boundary_phase, _curves_phase
from harness.verify import VerifyRequest, run_verify


def _cpu() -> float:
    own, children = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _request(plan: StudyPlan) -> BranchRequest:
    return BranchRequest(fmu=embedded_fmu(plan.model), parameter=plan.parameter, start=plan.start,
                         stop=plan.stop, values=dict(plan.values), settle=plan.settle)


def _curves(plan: StudyPlan, out: Path, parallel: Parallel) -> dict[str, Any]:
    request = _request(plan)
    sweep = run_sweep(request, plan.across, sweep_values(*plan.sweep), out=out, resume=True)
    curves, no_curve, on, _ = _curves_phase(plan, request, sweep, out, True, parallel.jobs)
    tps = [(pt.params[plan.across], pt.params[plan.parameter], kind)
           for c in curves for pt, kind in c.turning_points()]
    return {"points": [len(c.points) for c in curves], "turning_points": tps,
            "distances": [r["distance"] for r in on], "no_curve": no_curve,
            "njev": [h["njev"] for c in curves for h in c.diagnostics["halves"]],
            "nfev": [h["nfev"] for c in curves for h in c.diagnostics["halves"]]}


def _grid(plan: StudyPlan, out: Path, parallel: Parallel) -> dict[str, Any]:
    (glo, ghi, gn), (alo, ahi, an) = plan.grid
    request = VerifyRequest(embedded_fmu(plan.model),
                            ((plan.parameter, tuple(sweep_values(glo, ghi, gn))),
                             (plan.across, tuple(sweep_values(alo, ahi, an)))),
                            {k: v for k, v in plan.values.items() if k != plan.across}, plan.verify)
    grid = run_verify(request, out=out, overwrite=True, parallel=parallel)
    return {"verdicts": "".join(r["verdict"] for r in grid.runs),
            "rates": [r["growth_rate"] for r in grid.runs], "failed": len(grid.failed),
            "task_seconds": sum(r["seconds"] for r in grid.runs)}


def _boundary(plan: StudyPlan, out: Path, parallel: Parallel) -> dict[str, Any]:
    from continuation import HopfCurve

    done = json.loads((out / "hopf_curves.json").read_text(encoding="utf-8"))
    curves = [HopfCurve.from_dict(json.loads((out / name).read_text(encoding="utf-8")))
              for name in done["files"]]
    beside = _boundary_phase(plan, embedded_fmu(plan.model), curves, out, parallel, False, True,
                             False, True)
    runs = beside.doc["runs"] if beside is not None else []
    return {"verdicts": "".join(r["verdict"] for r in runs),
            "agree": sum(r["agrees"] for r in runs), "runs": len(runs),
            "rates": [r["growth_rate"] for r in runs],
            "task_seconds": sum(r["seconds"] for r in runs)}


PHASES: dict[str, Callable[[StudyPlan, Path, Parallel], dict[str, Any]]] = {
    "curves": _curves, "grid": _grid, "boundary": _boundary}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="a finished `fmubif study` folder")
    parser.add_argument("--phase", choices=sorted(PHASES), default="curves")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--profile", type=Path, help="write cProfile's statistics here")
    args = parser.parse_args()
    plan = PLANS["NoseGear"]
    with tempfile.TemporaryDirectory(prefix="study_phases_") as tmp:
        out = Path(tmp) / "study"
        shutil.copytree(args.folder, out)
        profiler = cProfile.Profile() if args.profile else None
        cpu, wall = _cpu(), time.perf_counter()
        if profiler is not None:
            profiler.enable()
        answers = PHASES[args.phase](plan, out, Parallel(jobs=args.jobs))
        if profiler is not None:
            profiler.disable()
            profiler.dump_stats(str(args.profile))
        wall, cpu = time.perf_counter() - wall, _cpu() - cpu
    print(json.dumps({"phase": args.phase, "jobs": args.jobs, "wall": round(wall, 2),
                      "cpu": round(cpu, 2), **answers}))


if __name__ == "__main__":
    main()
