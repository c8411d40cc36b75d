"""The flexible gear's shimmy amplitude from the cycle family against the FMU's own
Co-Simulation (CVODE inside the FMU, an integrator fmubif does not drive), at two speeds.

The family is the study's: the 20 kN leaking-damper branch, from its lower Hopf point
(6.02 m/s) on the default mesh (20 intervals of 4 points), its first 18 orbits (up to about
16.6 m/s, where the steering amplitude is near its largest, 0.054 rad). At the last two
orbits' speeds the FMU is simulated from the centre of the orbit with the steering angle
kicked by half the orbit's amplitude: the oscillation must grow onto the limit cycle, whose
half peak-to-peak steering angle over the last four periods is then the collocation's to
1 % (the issue's figure). Measured: -2.6e-5 at 14.2 m/s and -5e-6 at 16.6 m/s after 2 s (the
FMU's CVODE at relative tolerance 1e-6; at 1e-8 it took three times as long); the
slowest transient there decays by the second Floquet multiplier (|0.7| a period of 0.085 s,
about 4 1/s), so after 2 s what is left of the kick is below 1e-3 of the amplitude.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.cosim import CoSimulation
from harness.cycles import FamilyOptions, families, read_branch, run_cycles
from harness.parallel import Parallel

VALUES = {"Fz": 20000.0, "damper_scale": 0.03}
ORBITS = 18
STATE = "steering_angle"
DT = 1e-3   # about 80 samples a period; the peaks are refined by a parabola (error ~1e-5)
T_END = 2.0
TOL = 0.01  # the 1 %


@pytest.fixture(scope="module")
def family(gear_fmu: Path, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("gear")
    settings = [a for k, v in VALUES.items() for a in ("--set", f"{k}={v}")]
    assert main(["--quiet", "continue", str(gear_fmu), "--param", "V", "--start", "1",
                 "--stop", "80", *settings, "--out", str(out / "branch")]) == 0
    todo = families(read_branch(out / "branch"), [1], out, FamilyOptions(points=ORBITS))
    run = run_cycles(todo, parallel=Parallel(jobs=2))
    assert not run.failed, run.failed
    return run.families[1]


def refined_extremes(y: np.ndarray) -> tuple[float, float]:
    """The largest and smallest value of a sampled oscillation, each from the parabola
    through its sample and the two beside it."""
    def vertex(i: int) -> float:
        a, b, c = y[i - 1], y[i], y[i + 1]
        curvature = a - 2 * b + c
        return b if curvature == 0 else b - (c - a) ** 2 / (8 * curvature)

    inner = y[1:-1]
    return vertex(1 + int(np.argmax(inner))), vertex(1 + int(np.argmin(inner)))


def simulated_amplitude(fmu: Path, names: list[str], point) -> float:
    """Half peak-to-peak of the steering angle over the last four periods of a Co-Simulation
    run at the orbit's speed, from the orbit's centre with the steering angle kicked."""
    hi, lo = np.asarray(point.maximum), np.asarray(point.minimum)
    x0 = 0.5 * (hi + lo)
    k = names.index(STATE)
    x0[k] += 0.5 * point.amplitude[k]
    start = {**VALUES, "V": point.p, **dict(zip(names, x0.tolist()))}
    with CoSimulation(fmu, start, [STATE], DT, tolerance=1e-6) as run:
        run.advance(T_END)
        t, y = run.t, run.y[0]
    top, bottom = refined_extremes(y[t > T_END - 4 * point.period])
    return 0.5 * (top - bottom)


def test_amplitude_against_co_simulation_at_two_speeds(family, gear_fmu: Path) -> None:
    assert len(family.points) == ORBITS + 1 and family.points[0].label == "HB"
    names = family.state_names
    points = family.points[-2:]
    assert [pt.p for pt in points] == pytest.approx([14.2, 16.6], abs=0.3)
    with ThreadPoolExecutor(2) as pool:  # two instances, each in its own copy of the binary
        simulated = list(pool.map(lambda pt: simulated_amplitude(gear_fmu, names, pt), points))
    k = names.index(STATE)
    for pt, amplitude in zip(points, simulated):
        assert pt.stable
        assert amplitude == pytest.approx(pt.amplitude[k], rel=TOL), pt.p
