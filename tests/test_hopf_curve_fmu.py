"""The Hopf curve of TrailingWheel.fmu in (V, k), continued through the harness, against the
closed-form critical condition of docs/trailing_wheel.md."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from continuation import (ContinuationOptions, HopfCurveOptions, Steps, continue_equilibrium,
                          continue_hopf, hopf_start)
from harness import FmuModel, FmuSystem

Q = dict(c=7.0, c3=1.0, e=0.1, Cfa=2.0e4, sigma=0.3, Iz=1.0)


def k_on_boundary(v: np.ndarray) -> np.ndarray:
    """Solve c Iz V^2 + (c^2 sigma - Iz Cfa e (sigma - e)) V + c sigma (Cfa e^2 + k sigma) = 0 for k."""
    c, iz, s, e, cfa = Q["c"], Q["Iz"], Q["sigma"], Q["e"], Q["Cfa"]
    return -(c * iz * v**2 + (c * c * s - iz * cfa * e * (s - e)) * v + c * s * cfa * e * e) / (c * s * s)


def omega_at(v: np.ndarray, k: np.ndarray) -> np.ndarray:
    return np.sqrt((Q["c"] * v + Q["Cfa"] * Q["e"] ** 2 + k * Q["sigma"]) / (Q["Iz"] * Q["sigma"]))


def test_hopf_curve_in_speed_and_stiffness(trailing_wheel_fmu: Path) -> None:
    """At 20 points of the curve, k against the closed form to 1e-6 relative and omega to 1e-6
    (the curve's corrector converges to 1e-10; the Jacobian is exact, from directional
    derivatives)."""
    with FmuModel(trailing_wheel_fmu, start_values={"c3": Q["c3"], "k": 2000.0}) as model:
        system = FmuSystem(model, parameters=["V", "k"])
        branch = continue_equilibrium(system, np.zeros(3), [1.0, 2000.0],
                                      ContinuationOptions(parameter="V", p_min=1.0, p_max=80.0,
                                                          steps=Steps(ds=1.0, ds_max=4.0)))
        hopf = branch.special_of("HB")[0]
        curve = continue_hopf(system, *hopf_start(system, branch, hopf),
                              HopfCurveOptions(parameters=("V", "k"), p_min=(0.5, 500.0),
                                               p_max=(80.0, 1.0e4),
                                               steps=Steps(ds=20.0, ds_max=200.0, max_points=400)))
    v, k = curve.param("V"), curve.param("k")
    assert curve.success, curve.message
    assert len(v) >= 20
    pick = np.linspace(0, len(v) - 1, 20).round().astype(int)
    assert np.allclose(k[pick], k_on_boundary(v[pick]), rtol=1e-6, atol=0)
    assert np.allclose(curve.omega[pick], omega_at(v[pick], k[pick]), rtol=1e-6, atol=0)
    # from the lower critical speed at k = 2000 over the top of the curve (k = 7749 at
    # V = 27.5) and down again: it crosses k = 2000 a second time at the upper critical speed
    v1, v2 = branch.special_of("HB")[0].p, branch.special_of("HB")[1].p
    assert k.max() > 7700.0
    down = np.flatnonzero((k[:-1] > 2000.0) & (k[1:] <= 2000.0))
    assert down.size == 1
    j = down[0]
    v_cross = v[j] + (2000.0 - k[j]) * (v[j + 1] - v[j]) / (k[j + 1] - k[j])
    assert abs(v_cross - v2) < 1e-2 * v2  # linear interpolation between curve points
    assert abs(v[0] - v1) < 1e-8 * v1
