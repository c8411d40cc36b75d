"""Hopf points continued in two parameters, against closed-form Hopf curves and a
generalised Hopf (Bautin) point."""
import json
from dataclasses import replace

import numpy as np
import pytest

from continuation import (CURVE_STEPS, ContinuationOptions, FunctionSystem, Steps,
                          continue_equilibrium)
from continuation.hopf_curve import HopfCurve, HopfCurveOptions, continue_hopf, hopf_start

# Every point solves the defining system to the corrector tolerance (1e-10) with
# finite-difference f_x v (~1e-10): the curves come out ~1e-10 accurate; the issue asks 1e-6.
CURVE_REL = 1e-6


def brusselator() -> FunctionSystem:
    def f(x, p):
        A, B = p
        return np.array([A - (B + 1) * x[0] + x[0] ** 2 * x[1], B * x[0] - x[0] ** 2 * x[1]])
    return FunctionSystem(f, 2, ["A", "B"], ["X", "Y"])


def brusselator_curve(**kw):
    system = brusselator()
    branch = continue_equilibrium(system, [2.0, 0.5], [2.0, 1.0],
                                  ContinuationOptions(parameter="B", p_min=1.0, p_max=8.0,
                                                      steps=Steps(ds=0.05)))
    x0, p0, w0 = hopf_start(system, branch, branch.special_of("HB")[0])
    opts = HopfCurveOptions(parameters=("B", "A"), p_min=(0.0, 0.5), p_max=(20.0, 3.0),
                            steps=replace(CURVE_STEPS, ds=0.1), **kw)
    return continue_hopf(system, x0, p0, w0, opts)


@pytest.mark.parametrize("direction", [1, -1])
def test_brusselator_hopf_curve(direction):
    """Hopf curve B = 1 + A^2, omega = A, at the equilibrium (A, B/A): traced from the HB
    of the branch at A = 2 to the bound A = 3 (or 0.5)."""
    curve = brusselator_curve(direction=direction)
    assert curve.success, curve.message
    A, B = curve.param("A"), curve.param("B")
    np.testing.assert_allclose(B, 1 + A ** 2, rtol=CURVE_REL)
    np.testing.assert_allclose(curve.omega, A, rtol=CURVE_REL)
    np.testing.assert_allclose([pt.x for pt in curve.points], np.column_stack([A, B / A]),
                               rtol=CURVE_REL)
    assert curve.points[0].label == "EP" and curve.points[-1].label == "UZ"
    assert A[-1] == (3.0 if direction == 1 else 0.5)
    assert np.all(np.diff(A) * direction > 0) and len(curve.points) > 5
    assert all(pt.first_lyapunov < 0 for pt in curve.points)  # supercritical all along
    assert not curve.special_of("GH")


def test_lorenz_hopf_curve_in_r_and_sigma():
    """r_H(sigma) = sigma (sigma + b + 3) / (sigma - b - 1), omega^2 = b (sigma + r_H)."""
    b = 8.0 / 3.0

    def f(x, p):
        r, sigma = p
        return np.array([sigma * (x[1] - x[0]), r * x[0] - x[1] - x[0] * x[2], x[0] * x[1] - b * x[2]])
    system = FunctionSystem(f, 3, ["r", "sigma"])
    sigma0 = 10.0
    r0 = sigma0 * (sigma0 + b + 3) / (sigma0 - b - 1)
    c = np.sqrt(b * (r0 - 1))
    opts = HopfCurveOptions(parameters=("r", "sigma"), p_min=(0.0, 6.0), p_max=(200.0, 20.0),
                            steps=replace(CURVE_STEPS, ds=0.5, ds_max=5.0))
    curve = continue_hopf(system, [c, c, r0 - 1], [r0 + 0.1, sigma0], np.sqrt(b * (sigma0 + r0)), opts)
    assert curve.success, curve.message
    s, r = curve.param("sigma"), curve.param("r")
    np.testing.assert_allclose(r, s * (s + b + 3) / (s - b - 1), rtol=CURVE_REL)
    np.testing.assert_allclose(curve.omega, np.sqrt(b * (s + r)), rtol=CURVE_REL)
    assert s[-1] == 20.0 and all(pt.first_lyapunov > 0 for pt in curve.points)


def bautin(s2: float = -1.0) -> FunctionSystem:
    """z' = (b1 + i) z + b2 z|z|^2 + s2 z|z|^4 with b1 = a + 0.3 c, b2 = c - 1:
    Hopf curve a = -0.3 c (omega = 1), l1 = 2 b2 = 2 (c - 1) (|q| = 1, see
    test_continuation_normal_forms), generalised Hopf point at (a, c) = (-0.3, 1)."""
    def f(x, p):
        a, c = p
        b1, b2 = a + 0.3 * c, c - 1.0
        r2 = x[0] ** 2 + x[1] ** 2
        g = b2 * r2 + s2 * r2 ** 2
        return np.array([b1 * x[0] - x[1] + g * x[0], x[0] + b1 * x[1] + g * x[1]])
    return FunctionSystem(f, 2, ["a", "c"])


def test_generalised_hopf_point_of_the_bautin_normal_form():
    opts = HopfCurveOptions(parameters=("a", "c"), p_min=(-5.0, -1.0), p_max=(5.0, 3.0),
                            steps=replace(CURVE_STEPS, ds=0.1, ds_max=0.3))
    curve = continue_hopf(bautin(), [0.0, 0.0], [0.0, 0.0], 1.0, opts)
    assert curve.success, curve.message
    a, c = curve.param("a"), curve.param("c")
    np.testing.assert_allclose(a, -0.3 * c, atol=1e-9)
    np.testing.assert_allclose(curve.omega, 1.0, rtol=1e-9)
    l1 = np.array([pt.first_lyapunov for pt in curve.points])
    # l1 from third differences with Richardson (h = 1e-2): |error| ~ h^4 |f^(7)| ~ 1e-8
    np.testing.assert_allclose(l1, 2.0 * (c - 1.0), atol=1e-6)
    (gh,) = curve.special_of("GH")
    # on the GH point l1 = 0 to the accuracy of l1; c = 1 to the same (dl1/dc = 2)
    assert gh.params["c"] == pytest.approx(1.0, abs=1e-8)
    assert gh.params["a"] == pytest.approx(-0.3, abs=1e-8)
    assert abs(gh.first_lyapunov) < 1e-8
    labels = [pt.label for pt in curve.points]
    assert labels[0] == "EP" and labels[-1] == "UZ" and labels.count("GH") == 1


def test_curve_document_round_trip():
    curve = brusselator_curve()
    doc = json.loads(json.dumps(curve.to_dict()))
    assert doc["schema"] == "fmubif.curve/1" and doc["parameters"] == ["B", "A"]
    assert set(doc["points"][0]) == {"params", "x", "omega", "first_lyapunov", "label"}
    assert set(doc["points"][0]["params"]) == {"A", "B"}
    assert doc["fixed"] == {}
    back = HopfCurve.from_dict(doc)
    np.testing.assert_array_equal(back.param("A"), curve.param("A"))
    np.testing.assert_array_equal(back.omega, curve.omega)
    assert [pt.label for pt in back.points] == [pt.label for pt in curve.points]
    assert back.success and back.message == curve.message
    with pytest.raises(ValueError, match="fmubif.curve/1"):
        HopfCurve.from_dict({**doc, "schema": "fmubif.branch/1"})


def test_failed_hopf_start_is_reported():
    system = brusselator()  # no Hopf point anywhere near x = (2, 0.5), omega = 2 at B = 1
    curve = continue_hopf(system, [50.0, -3.0], [2.0, 1.0], 2.0,
                          HopfCurveOptions(parameters=("B", "A"),
                                           steps=replace(CURVE_STEPS, max_newton_iter=3)))
    assert not curve.success and curve.message.startswith("no start point")
    assert curve.points == []


def test_plot_hopf_curve_styles():
    import matplotlib
    matplotlib.use("Agg")
    from continuation import plot_hopf_curve

    opts = HopfCurveOptions(parameters=("a", "c"), p_min=(-5.0, -1.0), p_max=(5.0, 3.0),
                            steps=replace(CURVE_STEPS, ds=0.1, ds_max=0.3))
    curve = continue_hopf(bautin(), [0.0, 0.0], [0.0, 0.0], 1.0, opts)
    ax = plot_hopf_curve(curve)
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 1]
    # supercritical (c < 1, solid) then subcritical (dashed), split at the GH point
    assert [ln.get_linestyle() for ln in lines] == ["-", "--"]
    assert lines[0].get_xdata()[-1] == curve.special_of("GH")[0].params["a"]
    assert {t.get_text() for t in ax.texts} == {"EP", "GH", "UZ"}
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("a", "c")


def test_hopf_curve_with_a_parameter_in_large_units():
    """B given in units of 1e-4 (like a load in N beside a speed in m/s): the arclength is
    then almost all B, and the corrector's test must still hold the states to ~1e-10."""
    def f(x, p):
        A, B = p[0], 1e-4 * p[1]
        return np.array([A - (B + 1) * x[0] + x[0] ** 2 * x[1], B * x[0] - x[0] ** 2 * x[1]])
    system = FunctionSystem(f, 2, ["A", "B_small_units"])
    opts = HopfCurveOptions(parameters=("B_small_units", "A"), p_min=(0.0, 0.5),
                            p_max=(2e5, 3.0), steps=replace(CURVE_STEPS, ds=1e3, ds_min=1e-4, ds_max=1e4))
    curve = continue_hopf(system, [2.0, 2.5], [2.0, 5e4], 2.0, opts)
    assert curve.success, curve.message
    A, B = curve.param("A"), 1e-4 * curve.param("B_small_units")
    np.testing.assert_allclose(B, 1 + A ** 2, rtol=CURVE_REL)
    np.testing.assert_allclose([pt.x for pt in curve.points], np.column_stack([A, B / A]),
                               rtol=CURVE_REL)


def test_zero_hopf_point():
    """A Hopf oscillator (mu = a + 0.3 c, omega = 1) beside z' = (c - 1) - z^2, whose
    equilibria z = +-sqrt(c - 1) meet in a fold at c = 1. Along the Hopf curve a = -0.3 c
    the real eigenvalue -2 z crosses zero at c = 1: a zero-Hopf point at (-0.3, 1), where
    the curve turns back (z > 0 before, z < 0 after)."""
    def f(x, p):
        a, c = p
        mu, r2 = a + 0.3 * c, x[0] ** 2 + x[1] ** 2
        return np.array([mu * x[0] - x[1] - x[0] * r2, x[0] + mu * x[1] - x[1] * r2,
                         (c - 1.0) - x[2] ** 2])
    opts = HopfCurveOptions(parameters=("a", "c"), p_min=(-5.0, 0.0), p_max=(5.0, 2.0),
                            direction=-1, steps=replace(CURVE_STEPS, ds=0.1, ds_max=0.2))
    curve = continue_hopf(FunctionSystem(f, 3, ["a", "c"]), [0, 0, 1.0], [-0.6, 2.0], 1.0, opts)
    assert curve.success, curve.message
    (zh,) = curve.special_of("ZH")
    assert zh.params["c"] == pytest.approx(1.0, abs=1e-10)  # c - 1 = z^2: quadratic in s
    assert zh.params["a"] == pytest.approx(-0.3, abs=1e-10)
    assert abs(zh.x[2]) < 1e-8
    np.testing.assert_allclose(curve.param("a"), -0.3 * curve.param("c"), atol=1e-9)
    z = np.array([pt.x[2] for pt in curve.points])
    i = curve.points.index(zh)
    assert np.all(z[:i] > 0) and np.all(z[i + 1:] < 0)
    assert curve.points[-1].label == "UZ" and curve.points[-1].params["c"] == 2.0
    assert not curve.special_of("GH") and not curve.special_of("HH")


def test_double_hopf_point():
    """Two oscillators, mu_1 = a (omega 1) and mu_2 = c - 1 (omega 2): along the Hopf curve
    of the first, a = 0, the second pair crosses the axis at c = 1: double Hopf at (0, 1)."""
    def f(x, p):
        a, c = p
        r1, r2 = x[0] ** 2 + x[1] ** 2, x[2] ** 2 + x[3] ** 2
        m2 = c - 1.0
        return np.array([a * x[0] - x[1] - x[0] * r1, x[0] + a * x[1] - x[1] * r1,
                         m2 * x[2] - 2 * x[3] - x[2] * r2, 2 * x[2] + m2 * x[3] - x[3] * r2])
    opts = HopfCurveOptions(parameters=("a", "c"), p_min=(-1.0, 0.0), p_max=(1.0, 2.0),
                            steps=replace(CURVE_STEPS, ds=0.1, ds_max=0.3))
    curve = continue_hopf(FunctionSystem(f, 4, ["a", "c"]), np.zeros(4), [0.0, 0.0], 1.0, opts)
    assert curve.success, curve.message
    (hh,) = curve.special_of("HH")
    assert hh.params["c"] == pytest.approx(1.0, abs=1e-9)
    assert abs(hh.params["a"]) < 1e-9 and hh.omega == pytest.approx(1.0, rel=1e-9)
    assert all(pt.first_lyapunov == pytest.approx(-2.0, rel=1e-6) for pt in curve.points)


def test_curve_ends_at_a_bogdanov_takens_point():
    """x' = y, y' = b1 + b2 x + x^2 - x y: Hopf points at x = 0, b1 = 0, b2 < 0 with
    omega^2 = -b2; the curve ends at the Bogdanov-Takens point b = (0, 0), where omega = 0
    (it would otherwise retrace itself with -omega)."""
    def f(x, p):
        b1, b2 = p
        return np.array([x[1], b1 + b2 * x[0] + x[0] ** 2 - x[0] * x[1]])
    opts = HopfCurveOptions(parameters=("b1", "b2"), p_min=(-1.0, -2.0), p_max=(1.0, 1.0),
                            steps=replace(CURVE_STEPS, ds=0.05, ds_max=0.2))
    curve = continue_hopf(FunctionSystem(f, 2, ["b1", "b2"]), [0.0, 0.0], [0.0, -1.0], 1.0, opts)
    assert curve.success and "Bogdanov-Takens" in curve.message
    assert curve.points[0].label == "EP" and curve.points[-1].label == "BT"
    b1, b2 = curve.param("b1"), curve.param("b2")
    np.testing.assert_allclose(b1, 0.0, atol=1e-9)
    np.testing.assert_allclose(curve.omega ** 2, -b2, atol=1e-9)  # sqrt is ill-posed at 0
    assert np.all(np.diff(b2) > 0)
    bt = curve.points[-1]
    # omega is located to ~1e-12; b2 = -omega^2 and b1 hold to the corrector tolerance
    assert abs(bt.params["b2"]) < 1e-10 and abs(bt.params["b1"]) < 1e-10 and bt.omega < 1e-8
