"""The 80-state finite-difference branch side by side: BrusselatorChain.fmu (a test fixture,
no directional derivatives, dependencies declared), B from 2 to 6 through its Hopf point at
B = 5, settled and continued as harness.analysis.run_branch does it, four ways: the FMI calls
made from Python or by the compiled loops, the finite differences one state at a time (as
before both) or by column groups (the default is compiled loops with column groups).

Each branch is timed from opening the FMU to the end of the continuation (the validation of
the model description, once per file and process, is done before); the share of its time
spent inside the FMU is its derivative calls times the C driver's cost of one call
(benchmarks/driver.c).
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from continuation import continue_equilibrium
from harness import FmuModel, FmuSystem, JacobianOptions
from harness.analysis import BranchRequest, continuation_options, measure_noise, run_branch
from harness.fmi.archive import check_fmu
from harness.settle import settle
from tests.fixtures.brusselator_chain import HOPF_B

from .fmu_calls import CDriver
from .models import chain_fmu
from .table import Row

NATIVE_SECONDS = 0.29  # the issue's native Fortran continuation code on the same kind of branch
CONFIGURATIONS = {
    "Python path, one state at a time (as before)": JacobianOptions(compiled=False, column_groups=False),
    "Python path, column groups": JacobianOptions(compiled=False),
    "compiled loops, one state at a time": JacobianOptions(column_groups=False),
    "compiled loops, column groups": JacobianOptions(),
}


def branch(fmu: Path, options: JacobianOptions) -> dict:
    """One branch with `options`: seconds by phase, derivative calls, points, the Hopf point."""
    request = BranchRequest(fmu, "B", 2.0, 6.0)
    cpu, t0 = time.process_time(), time.perf_counter()
    with FmuModel(fmu, start_values={"B": request.start}) as model:
        system = FmuSystem(model, ["B"], jacobian=options)
        t1 = time.perf_counter()
        eq = settle(system, [request.start])
        t2 = time.perf_counter()
        floor = measure_noise(system, eq.x, np.array([request.start]))
        result = continue_equilibrium(system, eq.x, [request.start], continuation_options(request, floor))
        t3 = time.perf_counter()
    (hb,) = result.special_of("HB")
    return {"open": t1 - t0, "settle": t2 - t1, "continuation": t3 - t2, "total": t3 - t0,
            "cpu": time.process_time() - cpu, "derivatives": model.counters.derivatives, "points": len(result.points), "hopf": hb.p}


def run(repeats: int = 5) -> list[Row]:
    fmu = chain_fmu()
    check_fmu(fmu)  # its validation, cached, is not what the branches below compare
    with tempfile.TemporaryDirectory() as tmp:
        inside = CDriver(fmu, Path(tmp)).seconds_per_call(20000)
    # interleaved rounds, so that every configuration sees the same load; medians
    rounds = [{name: branch(fmu, options) for name, options in CONFIGURATIONS.items()} for _ in range(repeats)]
    rows, cpu = [], {}
    for name in CONFIGURATIONS:
        b = {key: float(np.median([r[name][key] for r in rounds])) for key in rounds[0][name]}
        cpu[name] = b["cpu"]
        calls = int(b["derivatives"])
        rows += [Row(f"BrusselatorChain (80 states, FD) branch B 2..6, {name}", b["total"], "s",
                     f"{b['cpu']:.2f} s of CPU; {b['points']:.0f} points, {calls} derivative calls; "
                     f"open {b['open']:.2f} s, settle {b['settle']:.2f} s, continuation "
                     f"{b['continuation']:.2f} s; HB at {b['hopf']:.10g} ({b['hopf'] / HOPF_B - 1:.1e} relative)"),
                 Row(f"BrusselatorChain branch, {name}: share of the time inside the FMU",
                     100 * calls * inside / b["total"], "%", f"{calls} calls x {inside * 1e6:.2f} us (C driver)")]
    # CPU seconds: on 2 shared cores, wall-clock seconds also measure the neighbours' load
    before, after = cpu[next(iter(CONFIGURATIONS))], cpu["compiled loops, column groups"]
    rows += [Row("BrusselatorChain branch: speed-up of compiled loops with column groups", before / after, "ratio",
                 "CPU seconds, against the Python path one state at a time"),
             Row("BrusselatorChain branch: compiled loops, column groups / native Fortran", after / NATIVE_SECONDS,
                 "ratio", f"CPU seconds; target <= 3; the issue's native code: {NATIVE_SECONDS} s")]
    for isolate, how in ((False, "in process"), (None, "isolated (the default for an FMU fmubif did not build)")):
        t0 = time.perf_counter()
        run_branch(BranchRequest(fmu, "B", 2.0, 6.0, isolate=isolate))
        rows.append(Row(f"BrusselatorChain branch by harness.analysis.run_branch, {how}", time.perf_counter() - t0,
                        "s", "defaults: compiled loops, column groups"))
    return rows
