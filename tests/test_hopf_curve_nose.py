"""The Hopf curve of TrailingWheel.fmu in (V, c) through its nose, against the closed form.

On the Routh-Hurwitz boundary of docs/trailing_wheel.md,
    F(V, c) = c Iz V^2 + (c^2 sigma - Iz Cfa e (sigma - e)) V + c sigma (Cfa e^2 + k sigma) = 0,
a quadratic in c whose positive root is the damping at which V is critical. Along it c has a
maximum (the nose: above it the wheel never shimmies), where F_V = 0 too:
    F_V = 2 c Iz V + c^2 sigma - Iz Cfa e (sigma - e) = 0,
    F - V F_V = c (sigma (Cfa e^2 + k sigma) - Iz V^2) = 0,
so V* = sqrt(sigma (Cfa e^2 + k sigma) / Iz) and c* is the positive root of F_V = 0 there:
    c* = (sqrt(Iz^2 V*^2 + sigma Iz Cfa e (sigma - e)) - Iz V*) / sigma.
With the defaults V* = sqrt(240) = 15.49 m/s, c* = (sqrt(360) - sqrt(240)) / 0.3 = 11.61.
"""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest

from continuation import (CURVE_STEPS, ContinuationOptions, FunctionSystem, HopfCurve,
                          HopfCurveOptions, Steps, continue_equilibrium, continue_hopf, hopf_start)
from harness import FmuModel, FmuSystem
from harness.cli import main
from harness.hopf_curves import CurveRequest

# Every point solves the defining system to the corrector's 1e-10 with the FMU's exact
# directional derivatives; 1e-6 of the ranges is the curves' tolerance (issue 19).
CURVE_REL = 1e-6
C_START = 7.0
# c in units 1e4 times smaller, so that it is ~1e5 beside V ~ 10: the gear's Fz beside V
LOAD_LIKE = 1.0e4


def c_on_curve(q: dict, v: np.ndarray) -> np.ndarray:
    """The positive root in c of F(V, c) = 0 (module docstring)."""
    iz, s, k, e, cfa = (q[n] for n in ("Iz", "sigma", "k", "e", "Cfa"))
    a2, a1, a0 = s * v, iz * v ** 2 + s * (cfa * e * e + k * s), -iz * cfa * e * (s - e) * v
    return (-a1 + np.sqrt(a1 * a1 - 4 * a2 * a0)) / (2 * a2)


def nose(q: dict) -> tuple[float, float]:
    """(V*, c*), the maximum of c on the curve (module docstring)."""
    iz, s, k, e, cfa = (q[n] for n in ("Iz", "sigma", "k", "e", "Cfa"))
    v = np.sqrt(s * (cfa * e * e + k * s) / iz)
    return float(v), float((np.sqrt(iz * iz * v * v + s * iz * cfa * e * (s - e)) - iz * v) / s)


@pytest.fixture(scope="module")
def wheel(trailing_wheel_fmu: Path) -> Iterator[FmuSystem]:
    with FmuModel(trailing_wheel_fmu, start_values={"c3": 1.0, "c": C_START}) as model:
        yield FmuSystem(model, parameters=["V", "c"])


def lower_hopf(system: FmuSystem) -> tuple[np.ndarray, np.ndarray, float]:
    """(x0, p0, omega0) at the lower critical speed of the branch in V at c = C_START."""
    branch = continue_equilibrium(system, np.zeros(3), [1.0, C_START],
                                  ContinuationOptions(parameter="V", p_min=1.0, p_max=80.0,
                                                      steps=Steps(ds=1.0, ds_max=4.0)))
    return hopf_start(system, branch, branch.special_of("HB")[0])


def in_load_like_units(system: FmuSystem) -> FunctionSystem:
    """The wheel with c given as LOAD_LIKE * c."""
    units = np.array([1.0, LOAD_LIKE])
    return FunctionSystem(lambda x, p: system.f(x, p / units), system.n, ["V", "c"],
                          system.state_names, jac_x=lambda x, p: system.jac_x(x, p / units))


def check_through_nose(curve: HopfCurve, q: dict, unit: float = 1.0) -> None:
    """From the lower critical speed at c = C_START over the nose, located as TP to 1e-6
    relative in both V and c (Brent's method on the sign change of the tangent's c
    component: the corrector's 1e-10 in c, ~1e-12 in V observed), and down the upper
    side past c = C_START to the bound V = 80 (UZ), every point on the closed form."""
    assert curve.success, curve.message
    v, c = curve.param("V"), curve.param("c") / unit
    np.testing.assert_allclose(c, c_on_curve(q, v), rtol=CURVE_REL, atol=0)
    v_star, c_star = nose(q)
    ((tp, kind),) = curve.turning_points()
    assert kind == "max"
    assert tp.params["V"] == pytest.approx(v_star, rel=CURVE_REL)
    assert tp.params["c"] / unit == pytest.approx(c_star, rel=CURVE_REL)
    assert c.max() == tp.params["c"] / unit
    assert v[0] < v_star < v[-1] and v[-1] == 80.0 and curve.points[-1].label == "UZ"
    upper = v > v_star
    assert c[upper].min() < C_START < c[upper].max()  # down the upper side, past c = 7


def test_nose_in_physical_units(wheel: FmuSystem, trailing_wheel) -> None:
    x0, p0, w0 = lower_hopf(wheel)
    curve = continue_hopf(wheel, x0, p0, w0, HopfCurveOptions(
        parameters=("V", "c"), p_min=(0.5, 0.0), p_max=(80.0, 20.0),
        steps=replace(CURVE_STEPS, ds=0.1)))
    check_through_nose(curve, trailing_wheel.params())


def test_nose_with_a_load_like_parameter(wheel: FmuSystem, trailing_wheel) -> None:
    """c in units making it ~1e5, as the gear's Fz: in raw units the arclength is c alone
    and ds_max = 0.5 moves it by 0.5 a point, so the budget of 200 points ends the curve
    ~100 units of c from its start (as before this option), short of the nose 4.6e4 away; with the
    parameters measured in units of their ranges it passes the nose as in physical units."""
    x0, p0, w0 = lower_hopf(wheel)
    system, p0 = in_load_like_units(wheel), p0 * [1.0, LOAD_LIKE]
    options = HopfCurveOptions(parameters=("V", "c"), p_min=(0.5, 0.0),
                               p_max=(80.0, 20.0 * LOAD_LIKE), steps=replace(CURVE_STEPS, ds=0.1))
    raw = continue_hopf(system, x0, p0, w0, options)
    assert raw.message == f"point budget of {CURVE_STEPS.max_points} reached"
    assert raw.param("c").max() < 1.01 * C_START * LOAD_LIKE and not raw.turning_points()
    scaled = continue_hopf(system, x0, p0, w0, replace(options, steps=replace(CURVE_STEPS, ds=0.01),
                                                       scales=(79.5, 20.0 * LOAD_LIKE)))
    check_through_nose(scaled, trailing_wheel.params(), LOAD_LIKE)


def test_frequency_in_units_of_the_start(wheel: FmuSystem, trailing_wheel) -> None:
    """With the parameters in units of their ranges and the harness's steps (ds_max = 0.05),
    omega in rad/s (52.7 to 62.7 along the curve, while V and c move by about one range)
    takes up most of each step: the curve needs 209 points to V = 80, and a budget of 150
    ends it early (on the gear, 22 rad/s beside 0.3 of the ranges ended both halves after
    400 points inside the box). In units of omega0 it needs 114."""
    x0, p0, w0 = lower_hopf(wheel)
    options = HopfCurveOptions(parameters=("V", "c"), p_min=(1.0, 4.0), p_max=(80.0, 14.0),
                               scales=(79.0, 10.0),
                               steps=replace(CURVE_STEPS, ds=CurveRequest.ds,
                                             ds_max=CurveRequest.ds_max, max_points=150))
    in_rad_s = continue_hopf(wheel, x0, p0, w0, options)
    assert in_rad_s.message == "point budget of 150 reached"
    curve = continue_hopf(wheel, x0, p0, w0, replace(options, omega_scale=w0))
    check_through_nose(curve, trailing_wheel.params())


def test_sweep_curve_through_the_nose(trailing_wheel_fmu: Path, tmp_path: Path,
                                      trailing_wheel) -> None:
    """`fmubif sweep --hopf-curves` over c = 4, 9, 14 (no Hopf point at 14, above the nose):
    one curve, from the lower Hopf point at c = 4 over the nose to V = 80 on the upper side,
    through both Hopf points at c = 9; its TP and message state the nose."""
    code = main(["--quiet", "sweep", str(trailing_wheel_fmu), "--param", "V", "--start", "1",
                 "--stop", "80", "--set", "c3=1", "--across", "c=4:14:3", "--hopf-curves",
                 "--out", str(tmp_path)])
    assert code == 0
    (only,) = sorted(tmp_path.glob("hopf_curve_*.json"))
    curve = HopfCurve.from_dict(json.loads(only.read_text()))
    assert curve.success, curve.message
    v, c = curve.param("V"), curve.param("c")
    q = trailing_wheel.params()
    np.testing.assert_allclose(c, c_on_curve(q, v), rtol=CURVE_REL, atol=0)
    ((tp, kind),) = curve.turning_points()
    v_star, c_star = nose(q)
    assert kind == "max" and tp.params["c"] == pytest.approx(c_star, rel=CURVE_REL)
    assert tp.params["V"] == pytest.approx(v_star, rel=CURVE_REL)
    assert f"TP (max c) at V = {v_star:.6g}, c = {c_star:.6g}" in curve.message
    assert v.min() == pytest.approx(trailing_wheel.critical_speeds(c=4.0)[0], rel=CURVE_REL)
    assert v.max() == 80.0
    sweep = json.loads((tmp_path / "sweep.json").read_text())
    assert len(sweep["boundary"]) == 3


@pytest.mark.parametrize("bad", [dict(scales=(1.0, 0.0)), dict(scales=(1.0,)),
                                 dict(scales=(1.0, float("inf"))), dict(omega_scale=-1.0)])
def test_scales_must_be_positive(bad: dict) -> None:
    with pytest.raises(ValueError):
        HopfCurveOptions(**bad)


def test_two_jobs_continue_both_halves_at_once(trailing_wheel_fmu: Path, trailing_wheel) -> None:
    """With two jobs each half of a curve runs on an FMU instance of its own, in a thread: the
    same curve (the same steps from the same start, to the FMU's round-off) through the nose,
    on the closed form."""
    from harness.analysis import BranchRequest, run_sweep
    from harness.hopf_curves import hopf_curves

    request = BranchRequest(trailing_wheel_fmu, "V", 1.0, 80.0, {"c3": 1.0})
    sweep = run_sweep(request, "c", [4.0, 14.0])  # no Hopf point at 14, above the nose
    box = CurveRequest(bounds=((1.0, 80.0), (4.0, 14.0)))
    (one,), _ = hopf_curves(request, sweep, box, jobs=1)
    (two,), _ = hopf_curves(request, sweep, box, jobs=2)
    assert len(two.points) == len(one.points) and two.message == one.message
    for name in ("V", "c"):
        np.testing.assert_allclose(two.param(name), one.param(name), rtol=1e-12, atol=0)
    q = trailing_wheel.params()
    np.testing.assert_allclose(two.param("c"), c_on_curve(q, two.param("V")), rtol=CURVE_REL)


@pytest.mark.parametrize("levels, curves_expected", [((4.0, 9.0, 14.0), 1), ((4.0, 9.0), 2)])
def test_every_sweep_hopf_point_lies_on_a_curve(trailing_wheel_fmu: Path, levels: tuple,
                                                curves_expected: int) -> None:
    """The sweep's Hopf points against the curves' own crossings of their levels, corrected
    on the defining system: within 1e-6 of the range of V (issue 19; measured 3e-15), where
    the polyline of the curve points alone sags by up to ~1e-4. Up to c = 14 one curve comes
    from c = 4 over the nose through both Hopf points at c = 9; with the box ending at c = 9
    the curves end there (UZ), on the Hopf points of that level."""
    from harness.analysis import BranchRequest, run_sweep
    from harness.hopf_curves import hopf_curves, on_curves

    request = BranchRequest(trailing_wheel_fmu, "V", 1.0, 80.0, {"c3": 1.0})
    sweep = run_sweep(request, "c", list(levels))
    box = CurveRequest(bounds=((1.0, 80.0), (levels[0], levels[-1])))
    curves, _ = hopf_curves(request, sweep, box)
    assert len(curves) == curves_expected
    rows = on_curves(request, sweep, curves, box.bounds)
    assert [r["c"] for r in rows] == [4.0, 9.0, 9.0]  # no Hopf point below 80 m/s at 14
    assert all(r["distance"] is not None for r in rows), rows
    assert max(r["distance"] for r in rows) < 1e-6, rows
