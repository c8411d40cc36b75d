"""Limit cycles of the Brusselator x' = A - (B + 1) x + x^2 y, y' = B x - x^2 y.

The equilibrium (A, B/A) has f_x = [[B - 1, A^2], [-B, -A^2]]: trace B - 1 - A^2, determinant
A^2, so a Hopf point at B_H = 1 + A^2 with omega = A and d Re(lambda)/dB = 1/2 there. The
cycles born there (supercritical, for every A > 0) have period 2 pi / A + O(B - B_H) and,
to leading order, the amplitude of the normal form: 2 |q_i| sqrt(-(1/2)(B - B_H) / (A l1)).
"""
from dataclasses import replace

import numpy as np
import pytest

from continuation import CYCLE_STEPS, CycleOptions, continue_cycles
from continuation.normal_form import first_lyapunov, hopf_eigenvectors
from continuation.system import ExtendedSystem, FunctionSystem

A = 2.0
B_H = 1.0 + A ** 2
X_H = np.array([A, B_H / A])


def brusselator() -> FunctionSystem:
    # no jac_x: the finite-difference Jacobian of ExtendedSystem is exercised here
    def f(x, p):
        a, b = p
        return np.array([a - (b + 1) * x[0] + x[0] ** 2 * x[1], b * x[0] - x[0] ** 2 * x[1]])
    return FunctionSystem(f, 2, ["A", "B"], ["X", "Y"])


@pytest.fixture(scope="module")
def branch():
    opts = CycleOptions(parameter="B", p_max=B_H + 0.5,
                        steps=replace(CYCLE_STEPS, ds=0.01, ds_max=0.1), ntst=20, ncol=4)
    b = continue_cycles(brusselator(), X_H, np.array([A, B_H]), A, opts)
    assert b.success, b.message
    return b


def test_family_is_supercritical_and_stable(branch):
    assert branch.points[0].label == "HB" and branch.points[-1].label == "UZ"
    assert np.all(branch.p[1:] > B_H)
    assert all(pt.stable for pt in branch.points[1:])
    # the trivial multiplier: collocation error of the monodromy, ~1e-6 at the largest orbit
    assert branch.diagnostics["max_trivial_multiplier_error"] < 1e-5
    assert [sp.label for sp in branch.special] == ["HB"]  # no LPC, PD or NS on the way


def test_period_near_onset_is_two_pi_over_A(branch):
    d = branch.p[1:] - B_H
    T = branch.period[1:]
    near = d < 1e-2
    assert near.sum() >= 4
    # the period moves by O(B - B_H): measured slope dT/dB = 0.873 at onset
    assert np.all(np.abs(T[near] - 2 * np.pi / A) <= 1.0 * d[near])
    # and its limit at onset, from a quadratic fit in B - B_H over d < 2e-2 (neglected
    # cubic term ~ d^3 < 1e-5 on the fit interval; measured intercept error 3e-8)
    fit = d < 2e-2
    intercept = np.polyfit(d[fit], T[fit], 2)[-1]
    assert intercept == pytest.approx(2 * np.pi / A, abs=1e-6)


def test_amplitude_near_onset_matches_the_normal_form(branch):
    ext = ExtendedSystem(brusselator(), np.array([A, B_H]), 1)
    J = ext.jac_x(X_H, B_H)
    l1 = first_lyapunov(ext, X_H, B_H, J, A)
    assert l1 < 0
    q, _ = hopf_eigenvectors(J, A)
    d = branch.p[1:] - B_H
    ratio = branch.amplitude[1:] / (2 * np.abs(q) * np.sqrt(-0.5 * d / (A * l1))[:, None])
    fit = d < 2e-2
    # x = x* + 2 Re(z q) + O(|z|^2) (mean shift, second harmonic) + O(|z|^3): the O(|z|^2)
    # terms take the same value at the maximum and the minimum of the first harmonic, so
    # (max - min)/2 is 2 |z| |q_i| (1 + O(|z|^2)) and the ratio is 1 + O(d). Quadratic fit
    # in d: neglected cubic term < 1e-5 on d < 2e-2; measured intercept error 6e-9.
    for i in range(2):
        intercept = np.polyfit(d[fit], ratio[fit, i], 2)[-1]
        assert intercept == pytest.approx(1.0, abs=1e-6)


def test_start_from_the_hopf_point_located_by_equilibrium_continuation():
    """The workflow: equilibrium branch -> HB special point -> its cycle family."""
    from continuation import ContinuationOptions, Steps, continue_equilibrium

    system = brusselator()
    eq = continue_equilibrium(system, [A, 1.0 / A], [A, 1.0],
                              ContinuationOptions(parameter="B", p_min=1.0, p_max=6.0,
                                                  steps=Steps(ds=0.1)))
    (hb,) = eq.special_of("HB")
    opts = CycleOptions(parameter="B", p_max=B_H + 0.05,
                        steps=replace(CYCLE_STEPS, ds=0.01, ds_max=0.02), ntst=20, ncol=4)
    cycles = continue_cycles(system, hb.x, np.array([A, hb.p]), hb.omega, opts)
    assert cycles.success, cycles.message
    assert cycles.points[0].p == hb.p
    # HB located to ~1e-10: the first orbit (B - B_H ~ 2e-5) has the onset period to O(d)
    first = cycles.points[1]
    assert first.period == pytest.approx(2 * np.pi / A, abs=1.0 * (first.p - B_H) + 1e-8)
    assert all(pt.stable for pt in cycles.points[1:])
