"""Cost of `fmubif cycles`: the gear's 20 kN family (issue 20's speed target), and a 3-state
FMU's family for contrast.

NoseGear (66 states, the study's 20 kN leaking-damper branch): the family from its lower Hopf
point, the first POINTS points (V 6.02 to about 8.5 m/s, the steps growing from 0.05 to the
largest; the whole family has 41), on the default mesh (20 intervals of 4 collocation points), with one FMU instance
and with two (what `--jobs 2` gives a single family: its collocation points split between
two instances evaluated in threads), in interleaved rounds so that both see the same load;
and the linearisation of one orbit (f, f_x and f_V at its 80 collocation points, the bulk of
a step's cost), likewise. A Jacobian here is one collocation point's f_x (the counts of the
family's diagnostics). TrailingWheel (3 states, c3 = 1): the family between its two Hopf
points on 50 intervals of 4 points, the issue's small vendor-style case, per point; and the
whole `fmubif cycles` command on it by default (HB 2, where family 1 ends, starts none)
against both Hopf points named.

Not a test: the times vary with the load of the machine (2 cores, shared), the ratios are
measured side by side, the counts are exact.
"""
from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from continuation.collocation import Collocation, linearise
from continuation.system import ExtendedSystem
from harness.cli import main
from harness.cycles import Family, FamilyOptions, Instances, families, read_branch, run_family
from harness.fmi.isolation import open_system

from .models import benchmark_fmu
from .table import Row

POINTS = 12
ROUNDS = 2
INSTANCES = (1, 2)
TW_ROUNDS = 5


def run() -> list[Row]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        return gear(folder) + trailing_wheel(folder)


def branch(folder: Path, model: str, values: dict[str, float]) -> Path:
    """The model's branch in V from 1 to 80 m/s, by `fmubif continue`."""
    out = folder / f"{model}-branch"
    settings = [arg for k, v in values.items() for arg in ("--set", f"{k}={v}")]
    assert main(["--quiet", "continue", str(benchmark_fmu(model)), "--param", "V", "--start", "1",
                 "--stop", "80", *settings, "--out", str(out)]) == 0
    return out


def gear(folder: Path) -> list[Row]:
    source = read_branch(branch(folder, "NoseGear", {"Fz": 20000.0, "damper_scale": 0.03}))
    family = families(source, [1], folder, FamilyOptions(points=POINTS))[0]
    seconds: dict[int, list[float]] = {n: [] for n in INSTANCES}
    for r in range(ROUNDS):
        for n in INSTANCES:
            start = time.perf_counter()
            cycles = run_family(replace(family, instances=n, out=folder / f"gear-{n}-{r}"))
            seconds[n].append(time.perf_counter() - start)
    d = cycles.diagnostics
    points = len(cycles.points) - 1  # the Hopf point is no step
    note = (f"{points} points to V = {cycles.points[-1].p:.3g}, {d['njev']} Jacobians, "
            f"{d['newton_iterations']} corrector iterations, {d['jacobian_updates']} chord "
            f"matrices from a fresh Jacobian; median of {ROUNDS} rounds")
    ratio = float(np.median(np.array(seconds[1]) / np.array(seconds[2])))
    rows = [Row(f"NoseGear: cycles from HB 1, {points} points, {n} FMU instance{'s' * (n > 1)}",
                float(np.median(seconds[n])), "s",
                f"{np.median(seconds[n]) / points:.2f} s a point" + (f"; {note}" if n == 1 else ""))
            for n in INSTANCES]
    rows.append(Row("NoseGear: cycles speed-up with 2 FMU instances", ratio, "ratio",
                    "median of per-round ratios"))
    return rows + orbit_linearisation(family)


def orbit_linearisation(family: Family) -> list[Row]:
    """f, f_x, f_V at the 80 collocation points of an orbit near the Hopf point (the equilibrium
    and 2 % of the nominals along a sinusoid), one instance against two, interleaved."""
    start = {**family.fixed, family.parameter: family.hopf_p}
    with open_system(family.fmu, [family.parameter], start) as a, \
            open_system(family.fmu, [family.parameter], start) as b:
        pair = Instances([a, b])
        try:
            coll = Collocation(a.n, 20, 4, scales=a.nominals)
            s = (coll.mesh[:-1, None] + coll.h[:, None] * coll.zc[None, :]).ravel()
            X = np.array(family.hopf_x) + 0.02 * a.nominals * np.sin(2 * np.pi * s)[:, None]
            systems = {1: ExtendedSystem(a, np.array([family.hopf_p]), 0),
                       2: ExtendedSystem(pair, np.array([family.hopf_p]), 0)}
            seconds: dict[int, list[float]] = {n: [] for n in INSTANCES}
            for _ in range(5):
                for n, ext in systems.items():
                    t0 = time.perf_counter()
                    linearise(ext, X, family.hopf_p)
                    seconds[n].append(time.perf_counter() - t0)
        finally:
            pair.close()
    rows = [Row(f"NoseGear: f, f_x, f_V at an orbit's {len(X)} collocation points, {n} instance{'s' * (n > 1)}",
                1e3 * float(np.median(seconds[n])), "ms",
                f"{1e3 * np.median(seconds[n]) / len(X):.1f} ms a collocation point; median of 5")
            for n in INSTANCES]
    rows.append(Row("NoseGear: linearisation speed-up with 2 FMU instances",
                    float(np.median(np.array(seconds[1]) / np.array(seconds[2]))), "ratio",
                    "median of per-round ratios"))
    return rows


def trailing_wheel(folder: Path) -> list[Row]:
    source = read_branch(branch(folder, "TrailingWheel", {"c3": 1.0}))
    family = families(source, [1], folder / "tw", FamilyOptions(ntst=50, ncol=4))[0]
    walls, continuations = [], []
    for r in range(TW_ROUNDS):  # the first also pays first calls (numpy's, the FMU's loading)
        start = time.perf_counter()
        cycles = run_family(replace(family, out=folder / f"tw-{r}"))
        walls.append(time.perf_counter() - start)
        continuations.append(cycles.diagnostics["seconds"])
    seconds = min(walls)
    points = len(cycles.points)
    d = {**cycles.diagnostics, "seconds": min(continuations)}
    return [Row("TrailingWheel: cycles HB 1 to HB 2, 50 intervals x 4 points", seconds, "s",
                f"{points} points, {1e3 * seconds / points:.1f} ms a point with the FMU opened "
                f"and the start's residual floor measured; {d['njev']} Jacobians, {d['nfev']} f; "
                f"ends: {d['end']}; the fastest of {TW_ROUNDS} runs"),
            Row("TrailingWheel: the continuation alone, a point", 1e3 * d["seconds"] / points,
                "ms", "issue 20: a native code 0.4 ms a point, target 1.2 ms"),
            *command_rows(folder, source.path.parent)]


def command_rows(folder: Path, branch_dir: Path) -> list[Row]:
    """`fmubif cycles` on TrailingWheel's branch by default (HB 2, where family 1 ends,
    starts none) against both Hopf points named (--hopf 1 --hopf 2: family 2 retraces family
    1's orbits from V2), whole commands in this process, interleaved rounds."""
    runs = {"every HB (the default)": [], "--hopf 1 --hopf 2": []}
    for r in range(TW_ROUNDS):
        for label, extra in zip(runs, ([], ["--hopf", "1", "--hopf", "2"])):
            start = time.perf_counter()
            assert main(["--quiet", "--figures", "none", "cycles", str(branch_dir), *extra,
                         "--ntst", "50", "--out", str(folder / f"cmd-{len(extra)}-{r}")]) == 0
            runs[label].append(time.perf_counter() - start)
    default, both = (min(v) for v in runs.values())
    return [Row(f"TrailingWheel: `fmubif cycles`, {label}, 50 intervals", min(v), "s",
                f"whole command, no figure; the fastest of {TW_ROUNDS}") for label, v in runs.items()] + [
        Row("TrailingWheel: `fmubif cycles` by default / with both Hopf points named", default / both,
            "ratio", "one family instead of two over the same orbits")]


if __name__ == "__main__":
    from .table import markdown

    print(markdown(run()))
