"""Period doubling (PD) and Neimark-Sacker (NS) on systems built so that the multipliers
are known in closed form.

Both have the unit circle r = 1, z = 0 of (x, y, z) as a cycle of period 2 pi for every a
(theta' = 1), with transverse coordinates w = (r - 1, z) obeying a linear equation:
  NS: w' = [[a, -b], [b, a]] w: multipliers 1 and exp(2 pi a) e^(+-2 pi i b), a complex
      pair crossing the unit circle at a = 0 with angle 2 pi b;
  PD: w = R(theta/2) xi with xi' = diag(a, -1) xi (a half twist per turn, a Moebius band):
      w' = (J/2 + R(theta/2) diag(a, -1) R(theta/2)^T) w with J the rotation generator,
      and R diag(a, -1) R^T = (a - 1)/2 I + (a + 1)/2 [[cos theta, sin theta],
      [sin theta, -cos theta]]. Over one turn R(pi) = -I: multipliers 1, -exp(2 pi a),
      -exp(-2 pi): a real multiplier crossing -1 at a = 0.
In Cartesian form x' = w1' cos theta - y, y' = w1' sin theta + x, z' = w2'. No jac_x:
the finite-difference Jacobian is used. The families start from the exact circle.
"""
from dataclasses import replace

import numpy as np
import pytest

from continuation import CYCLE_STEPS, CycleOptions, continue_cycles_from_orbit
from continuation.system import FunctionSystem

B = 0.3
# Located on the arclength to 1e-8 of the step, with the multipliers exact to ~1e-11:
# measured |a| < 1e-11 at both points.
P_TOL = 1e-8
TOL = 1e-8


def transverse(x, M):
    r = np.hypot(x[0], x[1])
    c, s = x[0] / r, x[1] / r
    dw = M(c, s) @ np.array([r - 1.0, x[2]])
    return np.array([dw[0] * c - x[1], dw[0] * s + x[0], dw[1]])


def ns_system() -> FunctionSystem:
    return FunctionSystem(
        lambda x, p: transverse(x, lambda c, s: np.array([[p[0], -B], [B, p[0]]])),
        3, ["a"], ["x", "y", "z"])


def pd_system() -> FunctionSystem:
    def M(a, c, s):
        half_turn = np.array([[0.0, -0.5], [0.5, 0.0]])
        return half_turn + (a - 1) / 2 * np.eye(2) + (a + 1) / 2 * np.array([[c, s], [s, -c]])
    return FunctionSystem(lambda x, p: transverse(x, lambda c, s: M(p[0], c, s)),
                          3, ["a"], ["x", "y", "z"])


def circle_family(system: FunctionSystem):
    theta = np.linspace(0.0, 2 * np.pi, 101)
    orbit = np.column_stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)])
    opts = CycleOptions(parameter="a", p_min=-0.1, p_max=0.1,
                        steps=replace(CYCLE_STEPS, ds=0.03, ds_max=0.05), ntst=20, ncol=4)
    branch = continue_cycles_from_orbit(system, theta, orbit, np.array([-0.1]), opts)
    assert branch.success, branch.message
    return branch


def test_neimark_sacker():
    branch = circle_family(ns_system())
    (ns,) = branch.special_of("NS")
    assert abs(ns.p) < P_TOL
    assert ns.multiplier == pytest.approx(np.exp(2j * np.pi * B), abs=TOL)
    assert not branch.special_of("PD") and not branch.special_of("LPC")
    for pt in branch.points:
        expected = np.exp(2 * np.pi * pt.p) * np.exp(2j * np.pi * B)
        pair = sorted(pt.multipliers, key=lambda m: abs(m - 1.0))[1:]
        assert min(abs(m - expected) for m in pair) < TOL
        assert min(abs(m - expected.conjugate()) for m in pair) < TOL
        assert pt.period == pytest.approx(2 * np.pi, rel=TOL)
        if abs(pt.p) > 1e-6:
            assert pt.stable == (pt.p < 0)


def test_period_doubling():
    branch = circle_family(pd_system())
    (pd,) = branch.special_of("PD")
    assert abs(pd.p) < P_TOL
    assert pd.multiplier == pytest.approx(-1.0, abs=TOL)
    assert not branch.special_of("NS") and not branch.special_of("LPC")
    for pt in branch.points:
        mu = np.sort_complex(pt.multipliers)
        expected = np.sort_complex(np.array([1.0, -np.exp(2 * np.pi * pt.p), -np.exp(-2 * np.pi)]))
        assert np.abs(mu - expected).max() < TOL
        if abs(pt.p) > 1e-6:
            assert pt.stable == (pt.p < 0)
