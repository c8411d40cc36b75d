"""Relaxation oscillations of Van der Pol, x'' - mu (1 - x^2) x' + x = 0 (x' = y), at
mu = 10 to 20, against the asymptotic period (Dorodnitsyn)

    T = (3 - 2 ln 2) mu + 3 a mu^(-1/3) - (2/3) ln(mu) / mu + O(1/mu),  a = 2.338107...

(a the first zero of Ai(-z)). The two-term formula neglects -(2/3) ln(mu)/mu + O(1/mu),
i.e. a relative error ~ (2/3 ln mu + c) / ((3 - 2 ln 2) mu^2): 1.6 % at mu = 10 and
0.5 % at mu = 20 (c ~ 1.5). So the test asks 2 % of the two-term formula on all of
[10, 20], and that its error falls like ln(mu)/mu^2 (the ratio of the errors at 20 and
at 10 is then (ln 20 / 400) / (ln 10 / 100) = 0.33).

The Hopf point mu = 0 of Van der Pol is degenerate (a linear centre), so the family is
started from one period of a time simulation at mu = 10 (continue_cycles_from_orbit). The
orbit has layers of width ~1/mu in t; the adaptive mesh puts the 80 intervals there.
"""
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from continuation import CYCLE_STEPS, CycleOptions, continue_cycles_from_orbit
from continuation.system import FunctionSystem

AIRY = 2.338107410459767
MU0, MU1 = 10.0, 20.0


def f(x, p):
    return np.array([x[1], p[0] * (1 - x[0] ** 2) * x[1] - x[0]])


def jac_x(x, p):
    mu = p[0]
    return np.array([[0.0, 1.0], [-2 * mu * x[0] * x[1] - 1.0, mu * (1 - x[0] ** 2)]])


def two_term(mu: float) -> float:
    return (3 - 2 * np.log(2)) * mu + 3 * AIRY * mu ** (-1 / 3)


@pytest.fixture(scope="module")
def simulated():
    """One period at mu = 10 between upward zero crossings of x, after the transient."""
    upward = lambda t, x: x[0]  # noqa: E731
    upward.direction = 1
    sol = solve_ivp(lambda t, x: f(x, [MU0]), (0.0, 60.0), [2.0, 0.0], method="Radau",
                    rtol=1e-7, atol=1e-9, jac=lambda t, x: jac_x(x, [MU0]), events=upward,
                    dense_output=True)
    t0, t1 = sol.t_events[0][-2:]
    t = np.linspace(t0, t1, 2001)
    return t, sol.sol(t).T


@pytest.fixture(scope="module")
def branch(simulated):
    t, x = simulated
    opts = CycleOptions(parameter="mu", p_min=0.0, p_max=MU1,
                        steps=replace(CYCLE_STEPS, ds=0.5, ds_max=2.0), ntst=80, ncol=4)
    system = FunctionSystem(f, 2, ["mu"], ["x", "y"], jac_x=jac_x)
    b = continue_cycles_from_orbit(system, t, x, np.array([MU0]), opts)
    assert b.success, b.message
    return b


def test_starts_on_the_simulated_orbit(branch, simulated):
    t, _ = simulated
    start = branch.points[0]
    assert start.label == "EP" and start.p == MU0
    # the event times of Radau (rtol 1e-7) give the period to ~1e-7 relative (measured:
    # collocation and simulation agree to 9e-10)
    assert start.period == pytest.approx(t[-1] - t[0], rel=1e-6)


def test_period_against_the_asymptotic_formula(branch):
    assert branch.points[-1].label == "UZ" and branch.points[-1].p == MU1
    assert np.all(np.diff(branch.p) > 0)
    error = np.array([pt.period / two_term(pt.p) - 1 for pt in branch.points])
    assert np.all(np.abs(error) < 0.02)
    # the two-term formula overestimates (the neglected terms are negative) ...
    assert np.all(error < 0)
    # ... and its error falls like ln(mu)/mu^2
    ratio = error[-1] / error[0]
    assert 0.25 < ratio < 0.4


def test_relaxation_cycles_are_stable(branch):
    for pt in branch.points:
        assert pt.stable
        # x swings between about -2 and 2: measured 2.014 at mu = 10, 2.008 at mu = 20
        assert pt.amplitude[0] == pytest.approx(2.0, abs=0.03)
    assert np.all(np.diff(branch.amplitude[:, 0]) < 0)
    # the monodromy of the stiff orbit: the trivial multiplier within 1e-4 of 1
    # (measured 2e-5 at mu = 20 on 80 intervals; it falls with the mesh width)
    assert branch.diagnostics["max_trivial_multiplier_error"] < 1e-4
