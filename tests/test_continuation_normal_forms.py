"""Continuation on normal forms whose special points are known in closed form.

Convention for the first Lyapunov coefficient (stated once, used throughout): Kuznetsov's
formula with |q| = 1 and <p, q> = 1, as MatCont and BifurcationKit normalise. For
    x' = mu x - y + s x (x^2 + y^2),  y' = x + mu y + s y (x^2 + y^2)
the complex coordinate z = <p, (x, y)> with q = (1, -i)/sqrt(2) is z = (x + i y)/sqrt(2),
so w = x + i y = sqrt(2) z and z' = (mu + i) z + 2 s z |z|^2: omega = 1 and l1 = 2 s.
(In the coordinate w itself, w' = (mu + i) w + s w |w|^2, i.e. "l1 = s" for |q| = 1/sqrt(2);
l1 scales with |q|^2, only its sign is invariant.)
"""
import numpy as np
import pytest

from continuation import ContinuationOptions, FunctionSystem, Steps, continue_equilibrium

# Special points are located by Brent's method to |ds| ~ 1e-12; the parameter is then
# limited by the corrector tolerance (1e-10) and by finite-difference Jacobians (~1e-10).
# Where the closed-form value is 0 the check is absolute.
P_TOL = 1e-8
# omega and l1: the issue asks for 1e-6 relative; the finite differences give ~1e-9.
NF_TOL = 1e-6


def hopf_normal_form(s: float) -> FunctionSystem:
    def f(x, p):
        mu, r2 = p[0], x[0] ** 2 + x[1] ** 2
        return np.array([mu * x[0] - x[1] + s * x[0] * r2, x[0] + mu * x[1] + s * x[1] * r2])
    return FunctionSystem(f, 2, ["mu"], ["x", "y"])


@pytest.mark.parametrize("s, verdict", [(-1.0, "supercritical"), (1.0, "subcritical")])
def test_hopf_normal_form(s, verdict):
    opts = ContinuationOptions(parameter="mu", p_min=-1.0, p_max=1.0, steps=Steps(ds=0.1, ds_max=0.3))
    branch = continue_equilibrium(hopf_normal_form(s), [0.0, 0.0], [-1.0], opts)
    assert branch.success, branch.message
    (hb,) = branch.special_of("HB")
    assert abs(hb.p) < P_TOL
    assert hb.omega == pytest.approx(1.0, rel=NF_TOL)
    assert hb.first_lyapunov == pytest.approx(2.0 * s, rel=NF_TOL)
    assert hb.criticality == verdict
    labels = [pt.label for pt in branch.points]
    assert labels[0] == "EP" and labels[-1] == "UZ" and branch.points[-1].p == 1.0
    # stable before the Hopf point, unstable after it
    assert all(pt.stable for pt in branch.points if pt.p < -1e-6)
    assert not any(pt.stable for pt in branch.points if pt.p > 1e-6)


@pytest.mark.parametrize("s", [-1.0, 1.0])
def test_hopf_coefficient_with_quadratic_terms_in_three_dimensions(s):
    """The normal form coupled to a stable direction and hidden by a change of
    coordinates, so that every term of Kuznetsov's formula contributes.

    In xi: xi1' = mu xi1 - xi2 + s xi1 r^2 + k xi1 xi3, xi2' likewise with xi2,
    xi3' = -lam xi3 + m r^2. The centre manifold is xi3 = (m / lam) r^2 + O(r^4), on which
    w' = (mu + i) w + (s + k m / lam) w |w|^2, so l1 = 2 (s + k m / lam) (|q| = 1).
    The state x = (xi1, xi2 + a xi1^2, xi3 + b xi1 (xi2 + a xi1^2)) is a near-identity
    change of coordinates: it leaves q, p and l1 unchanged but adds quadratic terms to
    every component of f (the B-terms of the formula).
    """
    k, m, lam, a, b = 1.0, 1.0, 2.0, 0.7, -1.3

    def f(x, p):
        mu = p[0]
        xi1, xi2 = x[0], x[1] - a * x[0] ** 2
        xi3 = x[2] - b * x[0] * x[1]
        r2 = xi1 ** 2 + xi2 ** 2
        g1 = mu * xi1 - xi2 + s * xi1 * r2 + k * xi1 * xi3
        g2 = xi1 + mu * xi2 + s * xi2 * r2 + k * xi2 * xi3
        g3 = -lam * xi3 + m * r2
        dx1 = g1
        dx2 = g2 + 2 * a * xi1 * g1
        dx3 = g3 + b * (dx1 * x[1] + x[0] * dx2)
        return np.array([dx1, dx2, dx3])

    opts = ContinuationOptions(parameter=0, p_min=-0.5, p_max=0.5, steps=Steps(ds=0.1))
    branch = continue_equilibrium(FunctionSystem(f, 3, ["mu"]), np.zeros(3), [-0.5], opts)
    (hb,) = branch.special_of("HB")
    expected = 2.0 * (s + k * m / lam)
    assert abs(hb.p) < P_TOL
    assert hb.omega == pytest.approx(1.0, rel=NF_TOL)
    assert hb.first_lyapunov == pytest.approx(expected, rel=NF_TOL)


def test_fold_normal_form_turns():
    """x' = p - x^2: x = +sqrt(p) (stable) and -sqrt(p) (unstable) meet at the fold p = 0."""
    system = FunctionSystem(lambda x, p: np.array([p[0] - x[0] ** 2]), 1, ["p"], ["x"])
    opts = ContinuationOptions(parameter="p", p_min=-1.0, p_max=1.0, direction=-1,
                               steps=Steps(ds=0.05))
    branch = continue_equilibrium(system, [1.0], [1.0], opts)
    assert branch.success, branch.message
    (lp,) = branch.special_of("LP")
    assert abs(lp.p) < P_TOL
    assert abs(lp.x[0]) < 1e-4  # x ~ sqrt(p error) at a fold: the state is located to ~1e-5
    assert not branch.special_of("HB") and not branch.special_of("BP")
    i = lp.index
    before, after = branch.points[:i], branch.points[i + 1:]
    # the parameter decreases to the fold and increases after it: the branch turns
    assert np.all(np.diff([pt.p for pt in before]) < 0)
    assert np.all(np.diff([pt.p for pt in after]) > 0)
    assert all(pt.x[0] > 0 and pt.stable for pt in before)
    assert all(pt.x[0] < 0 and not pt.stable for pt in after)
    # the branch ends on the bound p = 1, on the lower half x = -1
    assert branch.points[-1].label == "UZ"
    assert branch.points[-1].x[0] == pytest.approx(-1.0, abs=1e-9)


def test_pitchfork_branch_point():
    """x' = p x - x^3: the trivial branch x = 0 meets x^2 = p at the branch point p = 0."""
    system = FunctionSystem(lambda x, p: np.array([p[0] * x[0] - x[0] ** 3]), 1, ["p"])
    opts = ContinuationOptions(parameter="p", p_min=-1.0, p_max=1.0, steps=Steps(ds=0.1))
    branch = continue_equilibrium(system, [0.0], [-1.0], opts)
    (bp,) = branch.special_of("BP")
    assert abs(bp.p) < P_TOL
    assert not branch.special_of("LP")
    assert all(pt.stable == (pt.p < 0) for pt in branch.points if abs(pt.p) > 1e-6)


def test_hopf_exactly_on_a_branch_point_is_found_once():
    """Steps of exactly 0.25 from mu = -1 land on mu = 0, where the analytic Jacobian has
    Re lambda = 0 exactly: the crossing must still be seen, and only once."""
    def jac_x(x, p):
        return np.array([[p[0], -1.0], [1.0, p[0]]])  # at x = 0, where the branch lies
    base = hopf_normal_form(-1.0)
    system = FunctionSystem(base.f, 2, ["mu"], jac_x=jac_x)
    opts = ContinuationOptions(parameter="mu", p_min=-1.0, p_max=1.0, steps=Steps(ds=0.25, ds_max=0.25))
    branch = continue_equilibrium(system, [0.0, 0.0], [-1.0], opts)
    assert 0.0 in branch.p  # the situation this test is about
    (hb,) = branch.special_of("HB")
    assert hb.p == 0.0 and hb.omega == 1.0


def test_hopf_coefficient_of_a_non_polynomial_system():
    """The normal form in coordinates x1 = xi1, x2 = xi2 + phi(xi1) with
    phi(u) = a (1 - cos u) + b (exp(u) - 1 - u): phi(0) = phi'(0) = 0, so the change is
    near-identity and l1 = 2 s is unchanged, but f now has derivatives of every order:
    the finite differences of l1 are no longer exact (Richardson error ~ h^4 ~ 1e-8)."""
    s, a, b = -1.0, 0.8, 0.5

    def f(x, p):
        mu = p[0]
        xi1 = x[0]
        xi2 = x[1] - a * (1 - np.cos(xi1)) - b * (np.exp(xi1) - 1 - xi1)
        r2 = xi1 ** 2 + xi2 ** 2
        g1 = mu * xi1 - xi2 + s * xi1 * r2
        g2 = xi1 + mu * xi2 + s * xi2 * r2
        dphi = a * np.sin(xi1) + b * (np.exp(xi1) - 1)
        return np.array([g1, g2 + dphi * g1])

    opts = ContinuationOptions(parameter="mu", p_min=-0.5, p_max=0.5, steps=Steps(ds=0.1))
    (hb,) = continue_equilibrium(FunctionSystem(f, 2, ["mu"]), [0.0, 0.0], [-0.5], opts).special_of("HB")
    assert abs(hb.p) < P_TOL
    assert hb.omega == pytest.approx(1.0, rel=NF_TOL)
    assert hb.first_lyapunov == pytest.approx(2.0 * s, rel=NF_TOL)


def test_two_hopf_points_stable_unstable_stable():
    """mu(p) = (p - 1)(3 - p): the pattern of the shimmy study, a band of instability
    between two supercritical Hopf points at p = 1 and p = 3 (omega = 2 there, l1 = -2/2)."""
    def f(x, p):
        mu, r2 = (p[0] - 1.0) * (3.0 - p[0]), x[0] ** 2 + x[1] ** 2
        return np.array([mu * x[0] - 2 * x[1] - x[0] * r2, 2 * x[0] + mu * x[1] - x[1] * r2])

    opts = ContinuationOptions(parameter="p", p_min=0.0, p_max=4.0, steps=Steps(ds=0.1))
    branch = continue_equilibrium(FunctionSystem(f, 2, ["p"]), [0.0, 0.0], [0.0], opts)
    hbs = branch.special_of("HB")
    assert [round(hb.p, 9) for hb in hbs] == [1.0, 3.0]
    for hb, p_ref in zip(hbs, (1.0, 3.0)):
        assert hb.p == pytest.approx(p_ref, rel=P_TOL)
        assert hb.omega == pytest.approx(2.0, rel=NF_TOL)
        # z = (x + iy)/sqrt(2): c1 = -2, l1 = Re c1 / omega = -1
        assert hb.first_lyapunov == pytest.approx(-1.0, rel=NF_TOL)
    for pt in branch.points:
        if min(abs(pt.p - 1.0), abs(pt.p - 3.0)) > 1e-6:
            assert pt.stable == (not 1.0 < pt.p < 3.0)
