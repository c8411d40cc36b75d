"""Classical models with Hopf points in closed form: Brusselator and Lorenz."""
import numpy as np
import pytest

from continuation import ContinuationOptions, FunctionSystem, Steps, continue_equilibrium

# Located to ~1e-11 relative in practice (Brent on the critical eigenvalue's real part,
# corrector tolerance 1e-10); the issue asks for 1e-8.
P_REL = 1e-8
# omega is Im of the critical eigenvalue at the located point: same accuracy.
OMEGA_REL = 1e-8


def brusselator(analytic: bool) -> FunctionSystem:
    def f(x, p):
        A, B = p
        return np.array([A - (B + 1) * x[0] + x[0] ** 2 * x[1], B * x[0] - x[0] ** 2 * x[1]])

    def jac_x(x, p):
        A, B = p
        return np.array([[-(B + 1) + 2 * x[0] * x[1], x[0] ** 2],
                         [B - 2 * x[0] * x[1], -x[0] ** 2]])

    def jac_p(x, p):
        return np.array([[1.0, -x[0]], [0.0, x[0]]])

    extra = dict(jac_x=jac_x, jac_p=jac_p) if analytic else {}
    return FunctionSystem(f, 2, ["A", "B"], ["X", "Y"], **extra)


@pytest.mark.parametrize("A", [1.0, 2.0, 3.5])
@pytest.mark.parametrize("analytic", [False, True])
def test_brusselator_hopf(A, analytic):
    """Equilibrium (A, B/A); Hopf where trace = B - 1 - A^2 = 0, with omega^2 = det = A^2."""
    B_hopf = 1.0 + A ** 2
    opts = ContinuationOptions(parameter="B", p_min=0.5, p_max=B_hopf + 3.0, steps=Steps(ds=0.05))
    branch = continue_equilibrium(brusselator(analytic), [A, 0.5 / A], [A, 0.5], opts)
    assert branch.success, branch.message
    assert branch.fixed == {"A": A}
    (hb,) = branch.special_of("HB")
    assert hb.p == pytest.approx(B_hopf, rel=P_REL)
    assert hb.omega == pytest.approx(A, rel=OMEGA_REL)
    np.testing.assert_allclose(hb.x, [A, B_hopf / A], rtol=1e-8)
    assert hb.first_lyapunov < 0 and hb.criticality == "supercritical"
    # the start is not on the branch: Newton at fixed B found (A, B/A) first
    assert branch.points[0].label == "EP"
    np.testing.assert_allclose(branch.points[0].x, [A, 0.5 / A], rtol=1e-10)
    # chord corrector: far fewer Jacobian refreshes than steps
    assert branch.diagnostics["jacobian_updates"] < len(branch.points) / 2


def lorenz(sigma: float, b: float) -> FunctionSystem:
    def f(x, p):
        r = p[0]
        return np.array([sigma * (x[1] - x[0]), r * x[0] - x[1] - x[0] * x[2],
                         x[0] * x[1] - b * x[2]])
    return FunctionSystem(f, 3, ["r"], ["x", "y", "z"])


@pytest.mark.parametrize("sigma, b", [(10.0, 8.0 / 3.0), (16.0, 4.0)])
def test_lorenz_subcritical_hopf(sigma, b):
    """At C+ = (sqrt(b(r-1)), sqrt(b(r-1)), r-1) the characteristic polynomial is
    l^3 + (s+b+1) l^2 + b(s+r) l + 2sb(r-1); l = i w gives r_H = s(s+b+3)/(s-b-1) and
    w^2 = b(s + r_H). The Hopf point is subcritical (l1 > 0)."""
    r_hopf = sigma * (sigma + b + 3) / (sigma - b - 1)
    r0 = 2.0
    c = np.sqrt(b * (r0 - 1))
    opts = ContinuationOptions(parameter="r", p_min=r0, p_max=r_hopf + 5,
                               steps=Steps(ds=0.1, ds_max=2.0))
    branch = continue_equilibrium(lorenz(sigma, b), [c, c, r0 - 1], [r0], opts)
    assert branch.success, branch.message
    (hb,) = branch.special_of("HB")
    assert hb.p == pytest.approx(r_hopf, rel=P_REL)
    assert hb.omega == pytest.approx(np.sqrt(b * (sigma + r_hopf)), rel=OMEGA_REL)
    assert hb.first_lyapunov > 0 and hb.criticality == "subcritical"
    assert not branch.special_of("LP") and not branch.special_of("BP")
    # one real eigenvalue and a pair in the left half plane before, the pair right after
    before = [pt for pt in branch.points if pt.p < r_hopf - 1e-6]
    after = [pt for pt in branch.points if pt.p > r_hopf + 1e-6]
    assert all(pt.stable for pt in before) and not any(pt.stable for pt in after)
    assert all(np.sum(pt.eigenvalues.real > 0) == 2 for pt in after)


def test_lorenz_lyapunov_coefficient_against_exact_derivatives():
    """Lorenz is quadratic, so B is known exactly and C = 0: Kuznetsov's formula evaluated
    with the exact B must agree with the finite-difference one (here ~1e-10; the
    tolerance is the issue's 1e-6)."""
    from continuation.normal_form import hopf_eigenvectors

    sigma, b = 10.0, 8.0 / 3.0
    r_hopf = sigma * (sigma + b + 3) / (sigma - b - 1)
    c = np.sqrt(b)
    opts = ContinuationOptions(parameter="r", p_min=2.0, p_max=30.0, steps=Steps(ds=0.1, ds_max=2.0))
    (hb,) = continue_equilibrium(lorenz(sigma, b), [c, c, 1.0], [2.0], opts).special_of("HB")
    x, w = hb.x, hb.omega
    A = np.array([[-sigma, sigma, 0.0], [hb.p - x[2], -1.0, -x[0]], [x[1], x[0], -b]])

    def B(u, v):  # f2 = -x z, f3 = x y
        return np.array([0.0 * u[0], -(u[0] * v[2] + u[2] * v[0]), u[0] * v[1] + u[1] * v[0]])

    q, p = hopf_eigenvectors(A, w)
    np.testing.assert_allclose(A @ q, 1j * w * q, atol=1e-8)
    np.testing.assert_allclose(A.T @ p, -1j * w * p, atol=1e-8)
    assert np.vdot(p, q) == pytest.approx(1.0) and np.linalg.norm(q) == pytest.approx(1.0)
    exact = (-2 * np.vdot(p, B(q, np.linalg.solve(A, B(q, q.conj()))))
             + np.vdot(p, B(q.conj(), np.linalg.solve(2j * w * np.eye(3) - A, B(q, q))))
             ).real / (2 * w)
    assert hb.p == pytest.approx(r_hopf, rel=P_REL)
    assert exact > 0
    assert hb.first_lyapunov == pytest.approx(exact, rel=1e-6)
