"""Fold points continued in two parameters, against closed-form fold curves, cusp (CP),
Bogdanov-Takens (BT) and zero-Hopf (ZH) points.

Accuracy: the residuals use f_x v by Richardson-extrapolated differences (~1e-13) and
the corrector stops when its step is below 1e-10 (1 + |u|): the parameters of a point come
out within ~2e-11 of the curve, absolutely. Codimension-2 points are located by Brent's
method on their test function to ~1e-12 in arclength; the test functions are computed
from finite-difference Jacobians (~1e-10) and second differences (~1e-8 relative), which
set the tolerances below.
"""
import json
from dataclasses import replace

import numpy as np
import pytest

from continuation import (CURVE_STEPS, ContinuationOptions, FoldCurve, FoldCurveOptions,
                          FunctionSystem, HopfCurve, HopfCurveOptions, Steps, continue_equilibrium,
                          continue_fold, continue_hopf, fold_start, hopf_start, plot_fold_curve)

# the corrector's absolute accuracy in the parameters (see the module docstring)
CURVE_ABS = 1e-10


def fold_curve_from_branch(system, x0, p0, branch_opts, curve_opts, which=0):
    branch = continue_equilibrium(system, x0, p0, branch_opts)
    assert branch.success, branch.message
    return continue_fold(system, *fold_start(system, branch, branch.special_of("LP")[which]),
                         curve_opts)


def cusp_curve(jacobian: bool = False) -> FoldCurve:
    """x' = b1 + b2 x - x^3: folds where b2 = 3 x^2, b1 = -2 x^3, i.e. 4 b2^3 = 27 b1^2,
    a cusp at (0, 0) where f_xx = -6 x vanishes. From the fold of the branch at b2 = 1
    (x = -1/sqrt 3) the curve passes the cusp and ends on b2 = 2 with x = +sqrt(2/3).
    With `jacobian`, the system supplies f_x = b2 - 3 x^2 (used for f_x v and, by
    differences, for f_xx)."""
    jac = {"jac_x": lambda x, p: np.array([[p[1] - 3 * x[0] ** 2]])} if jacobian else {}
    system = FunctionSystem(lambda x, p: np.array([p[0] + p[1] * x[0] - x[0] ** 3]), 1,
                            ["b1", "b2"], ["x"], **jac)
    return fold_curve_from_branch(
        system, [-1.5], [-1.5, 1.0],
        ContinuationOptions(parameter="b1", p_min=-2.0, p_max=2.0, steps=Steps(ds=0.05)),
        FoldCurveOptions(parameters=("b1", "b2"), p_min=(-2.0, -1.0), p_max=(2.0, 2.0),
                         direction=-1, steps=replace(CURVE_STEPS, ds=0.05, ds_max=0.2)))


@pytest.mark.parametrize("jacobian", [False, True])
def test_cusp_normal_form(jacobian):
    curve = cusp_curve(jacobian)
    assert curve.success, curve.message
    b1, b2 = curve.param("b1"), curve.param("b2")
    x = np.array([pt.x[0] for pt in curve.points])
    (cp,) = curve.special_of("CP")
    # both sides of 4 b2^3 = 27 b1^2 vanish like x^6 at the cusp, so an absolute error d
    # of the point is a relative error ~ d / b2 there: relative 1e-8 holds for |b2| >= 1e-2
    # (measured: 4e-9 at b2 = 5e-3), absolute CURVE_ABS everywhere
    far = np.abs(b2) >= 1e-2
    assert far.sum() > 20
    lhs, rhs = 4 * b2 ** 3, 27 * b1 ** 2
    np.testing.assert_allclose(lhs[far], rhs[far], rtol=1e-8)
    np.testing.assert_allclose(b2, 3 * x ** 2, atol=CURVE_ABS, rtol=0)
    np.testing.assert_allclose(b1, -2 * x ** 3, atol=CURVE_ABS, rtol=0)
    assert abs(cp.params["b1"]) < 1e-8 and abs(cp.params["b2"]) < 1e-8 and abs(cp.x[0]) < 1e-8
    assert abs(cp.fold_coefficient) < 1e-8
    # a = f_xx / 2 = -3 x with |v| = 1 (up to the sign of v): nonzero away from the cusp
    a = curve.fold_coefficient
    np.testing.assert_allclose(np.abs(a), 3 * np.abs(x), atol=1e-7, rtol=0)
    i = curve.points.index(cp)
    assert np.all(x[:i] < 0) and np.all(x[i + 1:] > 0)
    assert [curve.points[0].label, curve.points[-1].label] == ["EP", "UZ"]
    assert curve.points[-1].params["b2"] == 2.0
    assert not curve.special_of("BT") and not curve.special_of("ZH")


@pytest.mark.parametrize("s", [-1.0, 1.0])
def test_bogdanov_takens_normal_form(s):
    """x' = y, y' = b1 + b2 x + x^2 + s x y: equilibria y = 0, b1 + b2 x + x^2 = 0, folds
    where b2 + 2 x = 0, i.e. b1 = b2^2 / 4; at a fold f_x = [[0, 1], [0, s x]], so the
    second eigenvalue s x vanishes at the origin: the Bogdanov-Takens point (0, 0)."""
    system = FunctionSystem(lambda x, p: np.array(
        [x[1], p[0] + p[1] * x[0] + x[0] ** 2 + s * x[0] * x[1]]), 2, ["b1", "b2"], ["x", "y"])
    curve = fold_curve_from_branch(
        system, [-0.6, 0.0], [-1.0, -1.0],
        ContinuationOptions(parameter="b1", p_min=-2.0, p_max=2.0, steps=Steps(ds=0.05)),
        FoldCurveOptions(parameters=("b1", "b2"), p_min=(-2.0, -1.5), p_max=(2.0, 1.0),
                         steps=replace(CURVE_STEPS, ds=0.05, ds_max=0.2)))
    assert curve.success, curve.message
    b1, b2 = curve.param("b1"), curve.param("b2")
    X = np.array([pt.x for pt in curve.points])
    np.testing.assert_allclose(b1, b2 ** 2 / 4, atol=CURVE_ABS, rtol=0)
    np.testing.assert_allclose(X, np.column_stack([-b2 / 2, 0 * b2]), atol=CURVE_ABS, rtol=0)
    (bt,) = curve.special_of("BT")
    # <w, v> = -s x / |w| is linear in arclength: located to the Jacobian's ~1e-10
    assert abs(bt.params["b1"]) < 1e-10 and abs(bt.params["b2"]) < 1e-10
    assert bt.fold_coefficient is None  # no w with <w, v> = 1 at BT
    assert not curve.special_of("CP")  # <w, f_xx(v, v)> = 2 w_2 != 0
    assert curve.points[-1].params["b2"] == 1.0 and np.all(np.diff(b2) > 0)


CSTR_BETA = 0.5


def cstr() -> FunctionSystem:
    def f(x, p):
        Da, B = p
        r = Da * (1 - x[0]) * np.exp(x[1])
        return np.array([-x[0] + r, -(1 + CSTR_BETA) * x[1] + B * r])
    return FunctionSystem(f, 2, ["Da", "B"], ["x1", "x2"])


def cstr_branch():
    """The branch in Da at B = 8: folds at x2 = 4/3 and 4 (the roots of k x2^2 - x2 + 1,
    k = 3/16, see the next test), a Hopf point between them."""
    return continue_equilibrium(cstr(), [0.0, 0.0], [0.0, 8.0], ContinuationOptions(
        parameter="Da", p_min=0.0, p_max=0.2, steps=Steps(ds=0.01, ds_max=0.05)))


CSTR_CURVE = dict(parameters=("Da", "B"), p_min=(0.0, 0.0), p_max=(1.0, 9.0), direction=-1,
                  steps=replace(CURVE_STEPS, ds=0.05, ds_max=0.5))


@pytest.fixture(scope="module")
def cstr_folds() -> FoldCurve:
    """The fold curve of the CSTR from the first fold of the branch, towards lower B."""
    system, branch = cstr(), cstr_branch()
    return continue_fold(system, *fold_start(system, branch, branch.special_of("LP")[0]),
                         FoldCurveOptions(**CSTR_CURVE))


def test_fold_curve_of_a_cstr(cstr_folds):
    """A first-order exothermic reaction in a cooled stirred tank (conversion x1,
    temperature x2; the large-activation-energy limit):
        x1' = -x1 + Da (1 - x1) e^x2,   x2' = -(1 + beta) x2 + B Da (1 - x1) e^x2.
    Equilibria: x1 = k x2 with k = (1 + beta) / B, Da = x1 e^-x2 / (1 - x1). Along a branch
    in Da, ln Da = ln x1 - x2 - ln(1 - x1) is stationary where 1/x2 - 1 + k/(1 - k x2) = 0,
    i.e. k x2^2 - x2 + 1 = 0. Solved for the parameters, the fold curve by x2 > 1:
        Da = (x2 - 1) e^-x2,   B = (1 + beta) x2^2 / (x2 - 1),   x1 = 1 - 1/x2.
    dDa/dx2 and dB/dx2 both vanish at x2 = 2: a cusp at (Da, B) = (e^-2, 4 (1 + beta)).
    At a fold det f_x = 0 and, with Da e^x2 = x2 - 1 there,
        tr f_x = -1/(1 - x1) - (1 + beta) + B x1 = beta x2 - (1 + beta),
    which vanishes at x2 = (1 + beta)/beta: with beta = 1/2 a Bogdanov-Takens point at
    x2 = 3, (Da, B) = (2 e^-3, 6.75)."""
    beta, curve = CSTR_BETA, cstr_folds
    assert curve.success, curve.message
    Da, B = curve.param("Da"), curve.param("B")
    X = np.array([pt.x for pt in curve.points])
    x2 = X[:, 1]
    np.testing.assert_allclose(Da, (x2 - 1) * np.exp(-x2), rtol=1e-9)
    np.testing.assert_allclose(B, (1 + beta) * x2 ** 2 / (x2 - 1), rtol=1e-9)
    np.testing.assert_allclose(X[:, 0], 1 - 1 / x2, rtol=1e-9)
    (cp,) = curve.special_of("CP")
    (bt,) = curve.special_of("BT")
    assert curve.points.index(cp) < curve.points.index(bt)
    # CP: the parameters are quadratic in x2 - 2 there, so they hold to 1e-10 while x2
    # holds only to the ~1e-8 of the second differences in <w, f_xx(v, v)>
    assert cp.params["Da"] == pytest.approx(np.exp(-2), abs=1e-10)
    assert cp.params["B"] == pytest.approx(4 * (1 + beta), abs=1e-10)
    assert cp.x[1] == pytest.approx(2.0, abs=1e-6)
    assert bt.params["Da"] == pytest.approx(2 * np.exp(-3), abs=1e-9)
    assert bt.params["B"] == pytest.approx(6.75, abs=1e-9)
    assert bt.x[1] == pytest.approx(3.0, abs=1e-9)
    end = curve.points[-1]  # B = 9 beyond the cusp: x2 = 3 + sqrt 3
    assert end.label == "UZ" and end.params["B"] == 9.0
    assert end.x[1] == pytest.approx(3 + np.sqrt(3), rel=1e-9)


def test_hopf_and_fold_curves_meet_at_the_bogdanov_takens_point(cstr_folds):
    """The Hopf curve of the CSTR from the branch's Hopf point ends (omega = 0) at the
    Bogdanov-Takens point located on its fold curve, x2 = 3, (Da, B) = (2 e^-3, 6.75)."""
    system, branch = cstr(), cstr_branch()
    hopf = continue_hopf(system, *hopf_start(system, branch, branch.special_of("HB")[0]),
                         HopfCurveOptions(**CSTR_CURVE))
    assert hopf.success and hopf.points[-1].label == "BT", hopf.message
    (bt,) = cstr_folds.special_of("BT")
    # on the Hopf curve omega^2, not omega, is linear in arclength near BT and the
    # defining system turns singular there: its end holds to ~1e-7 (measured 5e-8)
    for name in ("Da", "B"):
        assert hopf.points[-1].params[name] == pytest.approx(bt.params[name], abs=1e-6)


def zero_hopf_system() -> FunctionSystem:
    """A Hopf oscillator with mu = c - 1 (omega = 1) beside z' = a + c z - z^2, whose
    folds are at z = c/2, a = -c^2/4. Along that fold curve the pair c - 1 +- i crosses
    the axis at c = 1: a zero-Hopf point at (a, c) = (-1/4, 1), z = 1/2."""
    def f(x, p):
        a, c = p
        mu, r2 = c - 1.0, x[0] ** 2 + x[1] ** 2
        return np.array([mu * x[0] - x[1] - x[0] * r2, x[0] + mu * x[1] - x[1] * r2,
                         a + c * x[2] - x[2] ** 2])
    return FunctionSystem(f, 3, ["a", "c"])


def test_zero_hopf_point_on_a_fold_curve():
    opts = FoldCurveOptions(parameters=("a", "c"), p_min=(-2.0, -0.5), p_max=(2.0, 2.0),
                            steps=replace(CURVE_STEPS, ds=0.05, ds_max=0.3))
    curve = continue_fold(zero_hopf_system(), [0.0, 0.0, 0.0], [0.0, 0.0], opts)
    assert curve.success, curve.message
    a, c = curve.param("a"), curve.param("c")
    np.testing.assert_allclose(a, -c ** 2 / 4, atol=CURVE_ABS, rtol=0)
    np.testing.assert_allclose([pt.x[2] for pt in curve.points], c / 2, atol=CURVE_ABS, rtol=0)
    (zh,) = curve.special_of("ZH")
    # Re(c - 1 + i) of finite-difference eigenvalues: ~1e-10
    assert zh.params["c"] == pytest.approx(1.0, abs=1e-9)
    assert zh.params["a"] == pytest.approx(-0.25, abs=1e-9)
    assert zh.x[2] == pytest.approx(0.5, abs=1e-9)
    assert not curve.special_of("BT") and not curve.special_of("CP")
    # a = f_zz / 2 = -1 for v = e_z (up to the sign of v)
    np.testing.assert_allclose(np.abs(curve.fold_coefficient), 1.0, rtol=1e-7)


def test_fold_curve_document_and_plot():
    import matplotlib
    matplotlib.use("Agg")

    curve = cusp_curve()
    doc = json.loads(json.dumps(curve.to_dict()))
    assert doc["schema"] == "fmubif.curve/1" and doc["curve"] == "LP"
    assert doc["parameters"] == ["b1", "b2"]
    point = doc["points"][0]
    assert set(point) == {"params", "x", "omega", "first_lyapunov", "fold_coefficient", "label"}
    assert point["omega"] is None and point["first_lyapunov"] is None
    assert doc["diagnostics"]["success"] and doc["diagnostics"]["nfev"] > 0
    back = FoldCurve.from_dict(doc)
    np.testing.assert_array_equal(back.param("b1"), curve.param("b1"))
    assert [pt.label for pt in back.points] == [pt.label for pt in curve.points]
    with pytest.raises(ValueError, match="LP points"):
        HopfCurve.from_dict(doc)
    ax = plot_fold_curve(curve)
    assert {t.get_text() for t in ax.texts} == {"EP", "CP", "UZ"}
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("b1", "b2")


def test_failed_fold_start_is_reported():
    system = FunctionSystem(lambda x, p: np.array([1.0 + x[0] ** 2 + 0 * p[0] + 0 * p[1]]), 1,
                            ["a", "b"])  # no equilibrium at all
    curve = continue_fold(system, [0.0], [0.0, 0.0],
                          FoldCurveOptions(parameters=("a", "b"),
                                           steps=replace(CURVE_STEPS, max_newton_iter=3)))
    assert not curve.success and curve.message.startswith("no start point")
    assert curve.points == []
