"""Branch switching at branch points, against the closed-form second branches of the
transcritical and pitchfork normal forms and of a rotated two-dimensional system.

Accuracy: every point of the new branch is corrected like any branch point (step below
1e-10 (1 + |u|), |f| below 1e-9, usually far below after the last Newton step); the
branch point itself is located to ~1e-11 (finite-difference Jacobians, ~h^2 = 4e-11 for
cubic terms). The tangent from the branching equation only aims the first step.
"""
import json

import numpy as np
import pytest

from continuation import (Branch, ContinuationOptions, FunctionSystem, Steps, continue_equilibrium,
                          switch_branch)

BRANCH_ABS = 1e-10  # the tolerance along the new branch


def one_dimensional(f) -> FunctionSystem:
    return FunctionSystem(lambda x, p: np.array([f(x[0], p[0])]), 1, ["p"], ["x"])


def trivial_branch(system, opts, x0):
    branch = continue_equilibrium(system, x0, [opts.p_min], opts)
    assert branch.success, branch.message
    (bp,) = branch.special_of("BP")
    return branch, bp


@pytest.mark.parametrize("direction", [1, -1])
def test_transcritical_from_the_trivial_branch(direction):
    """x' = p x - x^2: the branch x = 0 meets x = p at the BP p = 0."""
    system = one_dimensional(lambda x, p: p * x - x ** 2)
    opts = ContinuationOptions(parameter="p", p_min=-1.0, p_max=1.0, steps=Steps(ds=0.1))
    branch, bp = trivial_branch(system, opts, [0.0])
    new = switch_branch(system, branch, bp, opts, direction)
    assert new.success, new.message
    p, x = new.p, new.x[:, 0]
    np.testing.assert_allclose(x, p, atol=BRANCH_ABS, rtol=0)  # measured 1.3e-12
    assert new.points[0].label == "BP" and new.special[0].label == "BP"
    assert new.points[-1].label == "UZ" and new.points[-1].p == direction * 1.0
    assert np.all(np.diff(p) * direction > 0) and len(new.points) > 3
    # x = p is stable for p > 0, where x = 0 is not (exchange of stability)
    assert all(pt.stable == (pt.p > 0) for pt in new.points[1:])
    info = new.diagnostics["branch_switch"]
    np.testing.assert_allclose(info["tangent"], direction * np.array([1, 1]) / np.sqrt(2),
                               atol=1e-8, rtol=0)
    assert info["angle_to_known"] == pytest.approx(np.pi / 4, abs=1e-8)
    assert new.diagnostics["nfev"] > 0 and not new.diagnostics["warnings"]


def test_transcritical_back_to_the_trivial_branch():
    """From the branch x = p, the BP leads to x = 0."""
    system = one_dimensional(lambda x, p: p * x - x ** 2)
    opts = ContinuationOptions(parameter="p", p_min=-1.0, p_max=1.0, steps=Steps(ds=0.1))
    branch, bp = trivial_branch(system, opts, [-1.0])
    np.testing.assert_allclose(branch.x[:, 0], branch.p, atol=BRANCH_ABS, rtol=0)
    new = switch_branch(system, branch, bp, opts, direction=1)
    assert new.success, new.message
    np.testing.assert_allclose(new.x[:, 0], 0.0, atol=BRANCH_ABS, rtol=0)
    assert new.p[-1] == 1.0


@pytest.mark.parametrize("direction, sign", [(1, 1.0), (-1, -1.0)])
def test_pitchfork(direction, sign):
    """x' = p x - x^3: from x = 0 to x = +-sqrt(p), whose tangent at the BP is vertical
    (direction +1: the half with x > 0). x^2 = p is checked rather than x = sqrt(p),
    whose slope is infinite at the BP."""
    system = one_dimensional(lambda x, p: p * x - x ** 3)
    opts = ContinuationOptions(parameter="p", p_min=-1.0, p_max=1.0, steps=Steps(ds=0.1))
    branch, bp = trivial_branch(system, opts, [0.0])
    new = switch_branch(system, branch, bp, opts, direction)
    assert new.success, new.message
    p, x = new.p, new.x[:, 0]
    np.testing.assert_allclose(x ** 2, p, atol=BRANCH_ABS, rtol=0)  # measured 4e-11: the BP's own p
    assert np.all(sign * x[1:] > 0) and np.all(np.diff(p[1:]) > 0)
    assert new.points[-1].p == 1.0 and new.points[-1].x[0] == pytest.approx(sign, abs=1e-12)
    assert all(pt.stable for pt in new.points[1:])  # supercritical: the new branch is stable
    np.testing.assert_allclose(new.diagnostics["branch_switch"]["tangent"], [sign, 0.0],
                               atol=1e-8, rtol=0)


def rotated_system(theta: float) -> FunctionSystem:
    """y1' = p y1 - y1^2, y2' = -y2 + y1^2 in coordinates x = R(theta) y: the branch x = 0
    meets x = R (p, p^2) at p = 0, where the null vector of f_x = R diag(0, -1) R^T is
    R e1 = (cos theta, sin theta), along no coordinate axis."""
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])

    def f(x, p):
        y = R.T @ x
        return R @ np.array([p[0] * y[0] - y[0] ** 2, -y[1] + y[0] ** 2])
    return FunctionSystem(f, 2, ["p"], ["x1", "x2"]), R


def test_two_dimensional_branch_point_with_a_rotated_null_vector():
    theta = 0.7
    system, R = rotated_system(theta)
    opts = ContinuationOptions(parameter="p", p_min=-1.0, p_max=1.0, steps=Steps(ds=0.1))
    branch, bp = trivial_branch(system, opts, [0.0, 0.0])
    assert abs(bp.p) < 1e-10
    new = switch_branch(system, branch, bp, opts, direction=1)
    assert new.success, new.message
    p = new.p
    expected = (R @ np.vstack([p, p ** 2])).T
    np.testing.assert_allclose(new.x, expected, atol=BRANCH_ABS, rtol=0)
    assert new.p[-1] == 1.0
    # the new tangent (R e1, 1)/sqrt 2 in (x, p)
    t = new.diagnostics["branch_switch"]["tangent"]
    np.testing.assert_allclose(t, np.append(R[:, 0], 1.0) / np.sqrt(2), atol=1e-8, rtol=0)
    doc = json.loads(json.dumps(new.to_dict()))
    back = Branch.from_dict(doc)
    assert back.points[0].label == "BP" and back.special[0].index == 0


def test_branch_point_between_curved_branches_in_three_dimensions():
    """y1' = (p - 1) y1 - y1^2, y2' = -q y2 + y1^2, y3' = -2 (y3 - sin p), in coordinates
    x = Q y (Q orthogonal, no axis special), q = 2 fixed: the branch y = (0, 0, sin p)
    meets y = (p - 1, (p - 1)^2 / q, sin p) at p = 1; both are curved."""
    Q = np.linalg.qr(np.array([[1.0, 2.0, 0.5], [-1.0, 0.3, 2.0], [0.2, -1.0, 1.0]]))[0]

    def f(x, par):
        p, q = par
        y = Q.T @ x
        return Q @ np.array([(p - 1) * y[0] - y[0] ** 2, -q * y[1] + y[0] ** 2,
                             -2 * (y[2] - np.sin(p))])
    system = FunctionSystem(f, 3, ["p", "q"])
    opts = ContinuationOptions(parameter="p", p_min=0.0, p_max=2.0, steps=Steps(ds=0.1))
    branch = continue_equilibrium(system, Q @ [0.0, 0.0, 0.0], [0.0, 2.0], opts)
    (bp,) = branch.special_of("BP")
    # located on the branch by the sign of a determinant of finite-difference Jacobians
    # (measured 1.1e-9 off); the new branch does not inherit this: its points are
    # corrected on f = 0
    assert bp.p == pytest.approx(1.0, abs=1e-8)
    for direction in (1, -1):
        new = switch_branch(system, branch, bp, opts, direction)
        assert new.success, new.message
        p = new.p
        y = np.vstack([p - 1, (p - 1) ** 2 / 2, np.sin(p)])
        # the first point is the BP itself, from the known branch (within 1e-8 of it)
        np.testing.assert_allclose(new.x[1:], (Q @ y).T[1:], atol=BRANCH_ABS, rtol=0)
        np.testing.assert_allclose(new.x[0], (Q @ y).T[0], atol=1e-8, rtol=0)
        assert new.p[-1] == (2.0 if direction == 1 else 0.0) and new.fixed == {"q": 2.0}


def test_not_a_branch_point_is_reported():
    """Asked to switch at a fold labelled as a BP: H_u = [-2x, 1] has full rank there, so
    there is no second branch, and the result says so."""
    system = one_dimensional(lambda x, p: p - x ** 2)  # a fold at p = 0, no BP
    opts = ContinuationOptions(parameter="p", p_min=-1.0, p_max=1.0, steps=Steps(ds=0.1))
    branch = continue_equilibrium(system, [1.0], [1.0], ContinuationOptions(
        parameter="p", p_min=-1.0, p_max=1.0, steps=Steps(ds=0.1), direction=-1))
    (lp,) = branch.special_of("LP")
    fake = type(lp)("BP", lp.p, lp.x, index=lp.index)
    new = switch_branch(system, branch, fake, opts)
    assert not new.success and new.message.startswith("no second branch")
    assert "full rank" in new.message
    assert new.points == []
    with pytest.raises(ValueError, match="not a branch point"):
        switch_branch(system, branch, lp, opts)
    with pytest.raises(ValueError, match="options continue"):
        switch_branch(FunctionSystem(lambda x, p: x * p[0], 1, ["p", "q"]), branch, fake,
                      ContinuationOptions(parameter="q"))
