"""The second derivatives in the corrector matrix of Hopf curves from f_x and f_p alone
(`CurveSystem.jv_derivatives`: d(f_x v)/da as the derivative of f_a along v, at the same
two points as d(f_x v)/dx), against their closed forms, and the curve they give against the
Brusselator's closed-form Hopf curve; `correct_hopf` against the same closed form."""
from dataclasses import replace

import numpy as np
import pytest

from continuation import (CURVE_STEPS, ContinuationOptions, FunctionSystem, Steps,
                          continue_equilibrium)
from continuation.curve_continuation import CurveSystem
from continuation.hopf_curve import HopfCurveOptions, continue_hopf, correct_hopf, hopf_start
from continuation.system import ExtendedSystem

# central differences of f_x and f_a with h = eps^(1/4) ~ 1.2e-4: truncation h^2 |f''''| / 6
# ~ 3e-9 for the O(1) derivatives below, rounding eps / h ~ 2e-12
SECOND_REL = 1e-7
CURVE_REL = 1e-6  # the curves' own tolerance (issue 19)


def smooth(with_jac_p: bool = True) -> FunctionSystem:
    """f = (sin(a x0) x1 + b x0^2, exp(b x1) - a x0 x1): every second derivative nonzero."""
    def f(x, p):
        a, b = p
        return np.array([np.sin(a * x[0]) * x[1] + b * x[0] ** 2, np.exp(b * x[1]) - a * x[0] * x[1]])

    def jac_x(x, p):
        a, b = p
        return np.array([[a * np.cos(a * x[0]) * x[1] + 2 * b * x[0], np.sin(a * x[0])],
                         [-a * x[1], b * np.exp(b * x[1]) - a * x[0]]])

    def jac_p(x, p):
        a, b = p
        return np.array([[x[0] * np.cos(a * x[0]) * x[1], x[0] ** 2],
                         [-x[0] * x[1], x[1] * np.exp(b * x[1])]])

    return FunctionSystem(f, 2, ["a", "b"], jac_x=jac_x, jac_p=jac_p if with_jac_p else None)


def closed_form(x, p, v):
    """d(f_x v)/dx and d(f_x v)/da of `smooth`, by hand."""
    a, b = p
    c, s, e = np.cos(a * x[0]), np.sin(a * x[0]), np.exp(b * x[1])
    dx = np.array([[(-a * a * s * x[1] + 2 * b) * v[0] + a * c * v[1], a * c * v[0]],
                   [-a * v[1], -a * v[0] + b * b * e * v[1]]])
    da = np.array([[(c * x[1] - a * x[0] * s * x[1]) * v[0] + x[0] * c * v[1], 2 * x[0] * v[0]],
                   [-x[1] * v[0] - x[0] * v[1], (e + b * x[1] * e) * v[1]]])
    return dx, da


@pytest.mark.parametrize("with_jac_p", [True, False])
def test_jv_derivatives_against_closed_form(with_jac_p: bool) -> None:
    """Both ways (from f_x and f_a along v where the system has jac_p; by differences of
    f_x v in the parameters where it has not) give the hand-derived derivatives."""
    x, p = np.array([0.7, -0.4]), np.array([1.3, 0.6])
    system = smooth(with_jac_p)
    curve = CurveSystem(ExtendedSystem(system, p, 0), 0, 1)
    assert curve.exact_parameter_columns == with_jac_p
    vs = (np.array([0.3, -1.1]), np.array([-0.8, 0.25]))
    f_a, parts = curve.jv_derivatives(x, p, vs)
    np.testing.assert_allclose(f_a, system.jac_p(x, p) if with_jac_p else smooth().jac_p(x, p),
                               rtol=1e-8)
    for v, (dx, da) in zip(vs, parts):
        want_dx, want_da = closed_form(x, p, v)
        np.testing.assert_allclose(dx, want_dx, rtol=SECOND_REL, atol=SECOND_REL)
        np.testing.assert_allclose(da, want_da, rtol=SECOND_REL, atol=SECOND_REL)


def test_jv_derivatives_cost_two_jacobians_per_vector() -> None:
    """With jac_p, each v costs f_x at x +- h v (plus f_p there), not 2 more in each parameter."""
    x, p = np.array([0.7, -0.4]), np.array([1.3, 0.6])
    for with_jac_p, jacobians in ((True, 4), (False, 8)):
        ext = ExtendedSystem(smooth(with_jac_p), p, 0)
        CurveSystem(ext, 0, 1).jv_derivatives(x, p, (np.array([0.3, -1.1]), np.array([1.0, 0.2])))
        assert ext.njev == jacobians


def brusselator(with_jacobians: bool) -> FunctionSystem:
    def f(x, p):
        A, B = p
        return np.array([A - (B + 1) * x[0] + x[0] ** 2 * x[1], B * x[0] - x[0] ** 2 * x[1]])

    def jac_x(x, p):
        A, B = p
        return np.array([[-(B + 1) + 2 * x[0] * x[1], x[0] ** 2], [B - 2 * x[0] * x[1], -x[0] ** 2]])

    def jac_p(x, p):
        return np.array([[1.0, -x[0]], [0.0, x[0]]])

    if not with_jacobians:
        return FunctionSystem(f, 2, ["A", "B"], ["X", "Y"])
    return FunctionSystem(f, 2, ["A", "B"], ["X", "Y"], jac_x=jac_x, jac_p=jac_p)


def brusselator_start(system: FunctionSystem):
    branch = continue_equilibrium(system, [2.0, 0.5], [2.0, 1.0],
                                  ContinuationOptions(parameter="B", p_min=1.0, p_max=8.0,
                                                      steps=Steps(ds=0.05)))
    return hopf_start(system, branch, branch.special_of("HB")[0])


def test_hopf_curve_with_exact_parameter_columns() -> None:
    """The Brusselator's Hopf curve B = 1 + A^2, omega = A, traced with the corrector matrix
    from f_x and f_p: on the closed form, with the same points as by finite differences of f
    (the matrix steers the corrector only, the residuals place the points)."""
    opts = HopfCurveOptions(parameters=("B", "A"), p_min=(0.0, 0.5), p_max=(20.0, 3.0),
                            steps=replace(CURVE_STEPS, ds=0.1))
    exact = brusselator(True)
    curve = continue_hopf(exact, *brusselator_start(exact), opts)
    assert curve.success, curve.message
    A, B = curve.param("A"), curve.param("B")
    np.testing.assert_allclose(B, 1 + A ** 2, rtol=CURVE_REL)
    np.testing.assert_allclose(curve.omega, A, rtol=CURVE_REL)
    plain = brusselator(False)
    other = continue_hopf(plain, *brusselator_start(plain), opts)
    assert len(other.points) == len(curve.points)
    np.testing.assert_allclose(other.param("A"), A, rtol=CURVE_REL)


def test_correct_hopf_at_a_level() -> None:
    """From a point off the curve, A fixed at 1.7: B = 1 + A^2, omega = A, x = (A, B/A)."""
    system = brusselator(True)
    A = 1.7
    opts = HopfCurveOptions(parameters=("B", "A"), p_min=(0.0, 0.5), p_max=(20.0, 3.0))
    x, p, omega = correct_hopf(system, np.array([1.68, 2.3]), np.array([A, 3.8]), 1.65, opts)
    np.testing.assert_allclose(p, [A, 1 + A ** 2], rtol=1e-9)
    np.testing.assert_allclose(x, [A, (1 + A ** 2) / A], rtol=1e-9)
    assert omega == pytest.approx(A, rel=1e-9)
