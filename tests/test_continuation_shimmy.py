"""The trailing-wheel shimmy model (docs/trailing_wheel.md) in plain Python: its two
critical speeds and its stability boundary in (V, c) are the roots of a quadratic.

    Iz psi'' = -k psi - c psi' - c3 psi'^3 - e Fy
    sigma Fy' = Cfa (V sin psi + e psi') - V cos psi Fy
The equilibrium is psi = psi' = Fy = 0; Routh-Hurwitz on the linearisation gives the
boundary c Iz V^2 + (c^2 sigma - Iz Cfa e (sigma - e)) V + c sigma (Cfa e^2 + k sigma) = 0
with omega^2 = (c V + Cfa e^2 + k sigma) / (Iz sigma) on it.
"""
from dataclasses import replace

import numpy as np
import pytest

from continuation import (CURVE_STEPS, ContinuationOptions, FunctionSystem, HopfCurveOptions, Steps,
                          continue_equilibrium, continue_hopf, hopf_start)

IZ, K, E, CFA, SIGMA, C3 = 1.0, 2000.0, 0.1, 2e4, 0.3, 50.0


def trailing_wheel() -> FunctionSystem:
    def f(x, p):
        psi, w, Fy = x
        V, c = p
        return np.array([w, (-K * psi - c * w - C3 * w ** 3 - E * Fy) / IZ,
                         (CFA * (V * np.sin(psi) + E * w) - V * np.cos(psi) * Fy) / SIGMA])
    return FunctionSystem(f, 3, ["V", "c"], ["psi", "psi_dot", "Fy"])


def boundary(V, c):
    return c * IZ * V ** 2 + (c ** 2 * SIGMA - IZ * CFA * E * (SIGMA - E)) * V \
        + c * SIGMA * (CFA * E ** 2 + K * SIGMA)


def omega(V, c):
    return np.sqrt((c * V + CFA * E ** 2 + K * SIGMA) / (IZ * SIGMA))


def test_two_critical_speeds():
    c = 7.0
    v1, v2 = sorted(np.roots([c * IZ, c ** 2 * SIGMA - IZ * CFA * E * (SIGMA - E),
                              c * SIGMA * (CFA * E ** 2 + K * SIGMA)]).real)
    opts = ContinuationOptions(parameter="V", p_min=1.0, p_max=80.0, steps=Steps(ds=1.0, ds_max=4.0))
    branch = continue_equilibrium(trailing_wheel(), np.zeros(3), [1.0, c], opts)
    assert branch.success, branch.message
    hb1, hb2 = branch.special_of("HB")
    assert hb1.p == pytest.approx(v1, rel=1e-8) and hb2.p == pytest.approx(v2, rel=1e-8)
    assert hb1.omega == pytest.approx(omega(v1, c), rel=1e-8)
    assert hb2.omega == pytest.approx(omega(v2, c), rel=1e-8)
    # stable, shimmy between the critical speeds, stable again
    for pt in branch.points:
        if min(abs(pt.p - v1), abs(pt.p - v2)) > 1e-6:
            assert pt.stable == (not v1 < pt.p < v2)
    # the cubic damping makes both Hopf points supercritical (the band of shimmy is bounded)
    assert hb1.criticality == hb2.criticality == "supercritical"


def test_stability_boundary_in_speed_and_damping():
    """From the lower critical speed at c = 7 up in c: the curve turns where the two roots
    meet (largest damping with shimmy) and comes back along the upper critical speed."""
    system = trailing_wheel()
    branch = continue_equilibrium(system, np.zeros(3), [1.0, 7.0],
                                  ContinuationOptions(parameter="V", p_min=1.0, p_max=80.0,
                                                      steps=Steps(ds=1.0, ds_max=4.0)))
    x0, p0, w0 = hopf_start(system, branch, branch.special_of("HB")[0])
    opts = HopfCurveOptions(parameters=("V", "c"), p_min=(0.5, 1.0), p_max=(80.0, 100.0),
                            steps=replace(CURVE_STEPS, ds=0.5, ds_max=2.0))
    curve = continue_hopf(system, x0, p0, w0, opts)
    assert curve.success, curve.message
    V, c = curve.param("V"), curve.param("c")
    # relative residual of the boundary: each term is ~1e3 - 1e5
    scale = c * IZ * V ** 2 + IZ * CFA * E * (SIGMA - E) * V + c * SIGMA * (CFA * E ** 2 + K * SIGMA)
    assert np.max(np.abs(boundary(V, c)) / scale) < 1e-8
    np.testing.assert_allclose(curve.omega, omega(V, c), rtol=1e-8)
    # it turned: c rose to its maximum and fell again, V passed the double root
    top = int(np.argmax(c))
    assert 0 < top < len(c) - 1 and c[-1] < c[top] and V[-1] > V[top] > V[0]
    assert curve.points[-1].label == "UZ"
