"""The analysis steps through an FMU end to end: TrailingWheel's Hopf points found by
settle + continuation against the closed form of docs/trailing_wheel.md."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from continuation import ContinuationOptions, FunctionSystem, Steps, continue_equilibrium
from harness.analysis import BranchRequest, run_branch, run_sweep, write_branch, write_sweep
from harness.errors import ResultExistsError

DEFAULTS = dict(V=3.0, k=2000.0, c=7.0, c3=1.0, e=0.1, Cfa=2.0e4, sigma=0.3, Iz=1.0)


def critical(q: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Critical speeds (Routh-Hurwitz) and the Hopf frequency sqrt(a1/a3) at each."""
    c, iz, s, e, cfa, k = q["c"], q["Iz"], q["sigma"], q["e"], q["Cfa"], q["k"]
    v = np.sort(np.roots([c * iz, c * c * s - iz * cfa * e * (s - e), c * s * (cfa * e * e + k * s)]).real)
    omega = np.sqrt((c * v + cfa * e * e + k * s) / (iz * s))
    return v, omega


def python_wheel(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The same equations in numpy, parameter vector p = [V]."""
    q = DEFAULTS
    psi, w, fy = x
    return np.array([w, (-q["k"] * psi - q["c"] * w - q["c3"] * w**3 - q["e"] * fy) / q["Iz"],
                     (q["Cfa"] * (p[0] * np.sin(psi) + q["e"] * w) - p[0] * np.cos(psi) * fy) / q["sigma"]])


@pytest.fixture(scope="module")
def wheel_branch(trailing_wheel_fmu: Path):
    return run_branch(BranchRequest(trailing_wheel_fmu, "V", 1.0, 80.0, {"c3": DEFAULTS["c3"]}))


def test_hopf_points_at_the_closed_form_speeds(wheel_branch) -> None:
    """Both HB located to 1e-8 relative in V (the continuation's localisation accuracy) and
    their frequencies to 1e-6 (eigenvalues of the exact Jacobian from directional derivatives)."""
    speeds, omegas = critical(DEFAULTS)
    hopf = wheel_branch.branch.special_of("HB")
    assert len(hopf) == 2
    assert np.allclose([h.p for h in hopf], speeds, rtol=1e-8, atol=0)
    assert np.allclose([h.omega for h in hopf], omegas, rtol=1e-6, atol=0)
    labels = [pt.label for pt in wheel_branch.branch.points]
    assert labels[0] == "EP" and labels[-1] == "UZ"
    # unstable exactly between the two Hopf points
    for pt in wheel_branch.branch.points:
        if pt.label is None:
            assert pt.stable == (not speeds[0] < pt.p < speeds[1])


def test_first_lyapunov_through_the_fmu_equals_python_model(wheel_branch) -> None:
    """l1 through the FMU (directional-derivative Jacobians, finite-difference higher
    derivatives) against the same formula on a pure-numpy model of the same equations; both use
    finite differences of third order, so 1e-4 relative is the agreement to expect."""
    system = FunctionSystem(python_wheel, n=3, parameter_names=["V"])
    ref = continue_equilibrium(system, np.zeros(3), [1.0],
                               ContinuationOptions(parameter="V", p_min=1.0, p_max=80.0,
                                                   steps=Steps(ds=1.0, ds_max=4.0)))
    ours = wheel_branch.branch.special_of("HB")
    theirs = ref.special_of("HB")
    assert [h.criticality for h in ours] == [h.criticality for h in theirs]
    assert np.allclose([h.first_lyapunov for h in ours], [h.first_lyapunov for h in theirs], rtol=1e-4)


def test_branch_files_round_trip(wheel_branch, tmp_path: Path) -> None:
    write_branch(wheel_branch, tmp_path)
    doc = json.loads((tmp_path / "branch.json").read_text())
    assert doc["schema"] == "fmubif.branch/1" and doc["parameter"] == "V"
    assert doc["fixed"] == {"c3": 1.0}
    assert doc["fmu"]["guid"] == wheel_branch.fmu["guid"]
    assert [s["p"] for s in doc["special"]] == [s.p for s in wheel_branch.branch.special]
    assert all(s["criticality"] in ("supercritical", "subcritical") for s in doc["special"])
    assert (tmp_path / "branch.png").stat().st_size > 10_000
    assert not (tmp_path / "branch.pdf").exists()  # PNG only unless asked (--figures)
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["calls"]["f"] > 0 and timing["seconds"]["continuation"] > 0
    with pytest.raises(ResultExistsError):
        write_branch(wheel_branch, tmp_path)


def test_sweep_boundary_follows_the_closed_form(trailing_wheel_fmu: Path, tmp_path: Path) -> None:
    """Quasi-2-parameter sweep over the damping c: every Hopf point on the closed-form curve."""
    request = BranchRequest(trailing_wheel_fmu, "V", 1.0, 80.0, {"c3": DEFAULTS["c3"]})
    sweep = run_sweep(request, "c", [6.0, 9.0], out=tmp_path)
    assert sorted(p.name for p in (tmp_path / "branches").iterdir()) == ["c=6.json", "c=9.json"]
    write_sweep(sweep, tmp_path)
    doc = json.loads((tmp_path / "sweep.json").read_text())
    assert doc["schema"] == "fmubif.sweep/1" and len(doc["branches"]) == 2
    assert doc["failed"] == []
    for c in (6.0, 9.0):
        want, _ = critical(dict(DEFAULTS, c=c))
        got = sorted(b["V"] for b in doc["boundary"] if b["c"] == c)
        assert np.allclose(got, want, rtol=1e-8)


def test_a_failing_branch_is_recorded_and_the_sweep_goes_on(trailing_wheel_fmu: Path, tmp_path: Path) -> None:
    """Iz = -1 is refused by the FMU (fmi2Error): that branch is recorded as failed with the
    FMU's message, the other branch is computed and written."""
    request = BranchRequest(trailing_wheel_fmu, "V", 1.0, 10.0)
    sweep = run_sweep(request, "Iz", [-1.0, 1.0], out=tmp_path)
    assert [r.branch.fixed["Iz"] for r in sweep.runs] == [1.0]
    assert len(sweep.failed) == 1 and sweep.failed[0]["Iz"] == -1.0
    assert "Iz" in sweep.failed[0]["error"]
    assert (tmp_path / "branches" / "Iz=1.json").exists()


def test_gear_branches_settle_at_the_fmu_residual_floor() -> None:
    """NoseGear solves its constraints iteratively, so its derivatives carry a floor of about
    1e-7 (scaled) that Newton cannot reduce; at Fz = 25 and 35 kN settling used to fail there.
    Newton now stops when its step is below 1e-10 of the nominals, and both branches run."""
    from harness.fmi.embedded import embedded_fmu

    request = BranchRequest(embedded_fmu("NoseGear"), "V", 1.0, 80.0, {"damper_scale": 0.03})
    sweep = run_sweep(request, "Fz", [25000.0, 35000.0])
    assert sweep.failed == []
    assert [r.branch.fixed["Fz"] for r in sweep.runs] == [25000.0, 35000.0]
    assert all(r.branch.success and r.branch.points[-1].label == "UZ" for r in sweep.runs)


def test_gear_branch_reaches_the_top_speed() -> None:
    """The gear's derivatives change by ~4e-7 when its inner solver starts from a point 1 %
    of the nominals away; a corrector tolerance below that failed near V = 79 m/s (MX). The
    floor is measured at the settled point and the branch runs to the bound."""
    from harness.fmi.embedded import embedded_fmu

    run = run_branch(BranchRequest(embedded_fmu("NoseGear"), "V", 1.0, 80.0,
                                   {"Fz": 20000.0, "damper_scale": 0.03}))
    assert run.branch.success, run.branch.message
    assert run.branch.points[-1].label == "UZ" and run.branch.points[-1].p == 80.0
    assert len(run.branch.special_of("HB")) == 2
