"""Cost of one derivative call and of one Jacobian, through the harness and inside the FMU,
with the FMI calls made by the compiled loops of harness.fmi.fastcall and made from Python.

The FMU-only time comes from driver.c, compiled here and calling the same binary from C;
the share of a harness call spent inside the FMU is their ratio, measured in the same run.
What the harness adds to each FMI call (its overhead) gives the share that an FMU whose call
costs 5 us would have: the issue's target is at least 50 % there. Rows for both paths are
measured in the same rounds.
"""
from __future__ import annotations

import subprocess
import tempfile
import time
from pathlib import Path
from typing import Callable

import fmpy
import numpy as np

from harness import FmuModel, FmuSystem, JacobianOptions

from .table import Row

HERE = Path(__file__).parent
PATHS = {"compiled loops": True, "Python path": False}
TARGET_CALL = 5e-6  # s: the share target holds for FMUs whose call costs this or more


def seconds_per_call(fn, calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


class CDriver:
    """driver.c compiled against the FMI headers of the installed fmpy, run on one FMU."""

    def __init__(self, fmu: Path, folder: Path) -> None:
        self.exe = folder / "driver"
        headers = Path(fmpy.__file__).parent / "c-code"
        subprocess.run(["cc", "-O2", f"-I{headers}", str(HERE / "driver.c"), "-o", str(self.exe), "-ldl"],
                       check=True)
        unzip = fmpy.extract(str(fmu), unzipdir=str(folder / "unzip"))
        md = fmpy.read_model_description(unzip)
        self.args = [str(Path(unzip) / "binaries" / "linux64" / f"{md.modelExchange.modelIdentifier}.so"),
                     md.guid, str(len(md.derivatives))]

    def seconds_per_call(self, calls: int) -> float:
        out = subprocess.run([str(self.exe), *self.args, str(calls)], check=True, capture_output=True, text=True)
        return float(out.stdout)


def share_at_target(overhead: float, inside: float) -> str:
    """The share inside an FMU whose call costs TARGET_CALL, with the harness's `overhead` per
    call, where that is measurable next to this FMU's own cost `inside`."""
    if overhead < inside:  # a costly FMU: its calls vary by more than the harness adds
        return "harness overhead within this FMU's call-to-call variation"
    share = TARGET_CALL / (TARGET_CALL + overhead)
    return f"overhead {overhead * 1e6:.1f} us: a {TARGET_CALL * 1e6:g} us FMU would be {100 * share:.0f} % inside"


def measure(fmu: Path, label: str, parameter: str, calls: int, repeats: int = 5) -> list[Row]:
    """Median of `repeats` interleaved rounds (C driver, then each path), so all see the same load."""
    with tempfile.TemporaryDirectory() as tmp, FmuModel(fmu) as model:
        driver = CDriver(fmu, Path(tmp))
        systems = {path: FmuSystem(model, parameters=[parameter], jacobian=JacobianOptions(compiled=compiled))
                   for path, compiled in PATHS.items()}
        some = systems["compiled loops"]
        x, p = some.start_state(some.p0), some.p0
        bump = np.zeros_like(x)
        bump[0] = 1e-9
        state = {"k": 0}

        def moved() -> np.ndarray:
            state["k"] ^= 1
            return x + bump * state["k"]  # a new state each call, as in a Jacobian

        rounds = [[driver.seconds_per_call(calls)] + [seconds_per_call(lambda s=s: s.f(moved(), p), calls)
                                                       for s in systems.values()] for _ in range(repeats)]
        inside, *through = np.median(rounds, axis=0)
        rows = [Row(f"{label}: derivative call, inside the FMU (C driver)", inside * 1e6, "us")]
        for k, path in enumerate(PATHS, start=1):
            share = np.median([r[0] / r[k] for r in rounds])
            rows += [Row(f"{label}: derivative call through harness, {path}", through[k - 1] * 1e6, "us",
                         share_at_target(through[k - 1] - inside, inside)),
                     Row(f"{label}: share of a call spent inside the FMU, {path}", 100 * share, "%",
                         "median of per-round ratios")]
        return rows + jacobians(model, label, parameter, x, p, moved, inside, calls, repeats)


def jacobians(model: FmuModel, label: str, parameter: str, x: np.ndarray, p: np.ndarray,
              moved: Callable[[], np.ndarray], inside: float, calls: int, repeats: int) -> list[Row]:
    """jac_x of each kind on each path, in interleaved rounds, with the FMI evaluations of one."""
    kinds = ["forward", "central"] + (["directional"] if model.provides_directional_derivative else [])
    systems = {(kind, path): FmuSystem(model, parameters=[parameter],
                                       jacobian=JacobianOptions(method=kind, compiled=compiled))
               for kind in kinds for path, compiled in PATHS.items()}
    if systems["forward", "compiled loops"].column_groups.count < len(x):  # dependencies declared
        systems["forward", "compiled loops, one state at a time"] = FmuSystem(
            model, parameters=[parameter], jacobian=JacobianOptions(method="forward", column_groups=False))
    n_jac = max(10, calls // (10 * len(x)))
    # interleaved rounds (each kind and path once per round), so that all see the same load;
    # a new state each time: the FMU caches one point's Jacobian
    rounds = [{key: seconds_per_call(lambda s=s: s.jac_x(moved(), p), n_jac) for key, s in systems.items()}
              for _ in range(repeats)]
    seconds = {key: float(np.median([r[key] for r in rounds])) for key in systems}
    rows = []
    for (kind, path), s in systems.items():
        before = model.counters.copy()
        s.jac_x(moved(), p)
        count = sum(model.counters.since(before)[c] for c in ("derivatives", "directional"))
        note = f"{count} FMI evaluations"
        if kind == "forward":  # derivative calls only: the C driver's cost applies
            note += "; per evaluation, " + share_at_target(seconds[kind, path] / count - inside, inside)
        rows.append(Row(f"{label}: Jacobian, {kind}, {path}", seconds[kind, path] * 1e3, "ms", note))
    if "directional" in kinds:
        rows.append(Row(f"{label}: exact / forward-difference Jacobian time",
                        float(np.median([r["directional", "compiled loops"] / r["forward", "compiled loops"]
                                         for r in rounds])),
                        "ratio", "target <= 1/3; compiled loops; median of per-round ratios"))
    else:
        rows.append(Row(f"{label}: exact Jacobian", float("nan"), "-", "FMU provides no directional derivatives"))
    return rows


def run() -> list[Row]:
    from .models import benchmark_fmu, chain_fmu

    return (measure(benchmark_fmu("TrailingWheel"), "TrailingWheel", "V", 20000)
            + measure(chain_fmu(), "BrusselatorChain", "B", 20000)
            + measure(benchmark_fmu("NoseGear"), "NoseGear", "V", 3000))
