"""Wall-clock cost of the analysis steps on the gear: one branch, and the 10-load sweep in
one process and in two worker processes, measured side by side; every branch settled and
continued as the study does it (harness.study.PLANS)."""
from __future__ import annotations

import time

from harness.analysis import BranchRequest, run_branch, run_sweep, sweep_values
from harness.parallel import Parallel
from harness.study import PLANS

from .models import benchmark_fmu
from .table import Row


def run() -> list[Row]:
    plan = PLANS["NoseGear"]
    request = BranchRequest(benchmark_fmu(plan.model), plan.parameter, plan.start, plan.stop, dict(plan.values),
                            settle=plan.settle)
    t0 = time.perf_counter()
    one = run_branch(request)
    t1 = time.perf_counter()
    loads = sweep_values(*plan.sweep)
    seconds = {}
    for jobs in (1, 2):
        start = time.perf_counter()
        sweep = run_sweep(request, "Fz", loads, parallel=Parallel(jobs=jobs))
        seconds[jobs] = time.perf_counter() - start
    calls = sum(r.calls.get("f", 0) for r in sweep.runs)
    return [Row("NoseGear: branch V 1..80 at Fz = 20 kN", t1 - t0, "s", f"{len(one.branch.points)} points"),
            Row("NoseGear: sweep of 10 loads, --jobs 1", seconds[1], "s",
                f"{len(sweep.runs)} branches, {calls} f calls, {len(sweep.failed)} failed"),
            Row("NoseGear: sweep of 10 loads, --jobs 2", seconds[2], "s"),
            Row("NoseGear: sweep speed-up with 2 workers", seconds[1] / seconds[2], "ratio", "2 cores")]
