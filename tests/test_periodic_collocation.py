"""The collocation discretisation on its own: quadrature, phase row, Jacobian, monodromy,
extrema and mesh adaptation, each against an exact value."""
import numpy as np
import pytest
import scipy.linalg as sla

from continuation.collocation import Collocation, stability_function
from continuation.system import ExtendedSystem, FunctionSystem

MESH = np.array([0.0, 0.1, 0.35, 0.5, 0.8, 1.0])  # non-uniform, 5 intervals


def nodes_of(coll: Collocation, *functions) -> np.ndarray:
    return np.column_stack([fun(coll.times) for fun in functions])


def test_the_inner_product_integrates_products_of_profiles_exactly():
    coll = Collocation(1, 5, 4, MESH)
    X = nodes_of(coll, lambda s: s ** 4 - 2 * s ** 2)  # represented exactly (degree 4)
    exact = 1 / 9 - 4 / 7 + 4 / 5                      # int_0^1 (s^4 - 2 s^2)^2 ds
    u = coll.pack(X, 0.0, 0.0)                          # T and lam add their squares
    assert coll.inner(u, u) == pytest.approx(exact, rel=1e-13)


def test_phase_row_is_the_integral_against_the_reference_derivative():
    coll = Collocation(2, 5, 3, MESH)
    ref = nodes_of(coll, lambda s: s ** 3, lambda s: 1 - s ** 2)
    x = nodes_of(coll, lambda s: s, lambda s: s ** 2)
    # int_0^1 s * 3 s^2 + s^2 * (-2 s) ds = 3/4 - 1/2
    u = coll.pack(x, 2.0, 0.5)
    assert coll.phase_row(ref) @ u == pytest.approx(0.25, rel=1e-13)


def test_extrema_of_the_collocation_polynomial():
    coll = Collocation(1, 5, 3)  # nodes at multiples of 1/15: the maximum s = 1/2 is not one
    hi, lo = coll.extrema(nodes_of(coll, lambda s: s * (1 - s)))
    assert hi[0] == pytest.approx(0.25, abs=1e-14) and lo[0] == pytest.approx(0.0, abs=1e-14)


def nonlinear() -> ExtendedSystem:
    def f(x, p):
        return np.array([p[0] * x[0] - x[1] * x[0] ** 2, np.sin(x[0]) + p[0] ** 2 * x[1]])
    return ExtendedSystem(FunctionSystem(f, 2, ["k"]), np.array([0.7]), 0)


def test_sparse_jacobian_matches_finite_differences_of_the_residual():
    coll = Collocation(2, 4, 3, np.array([0.0, 0.2, 0.5, 0.9, 1.0]))
    ext = nonlinear()
    u = np.random.default_rng(1).standard_normal(coll.size)
    J = coll.assemble(ext, u).jacobian.toarray()
    fd = np.empty_like(J)
    h = 1e-6
    for k in range(coll.size):
        e = np.zeros(coll.size)
        e[k] = h
        fd[:, k] = (coll.assemble(ext, u + e, jacobian=False).residual
                    - coll.assemble(ext, u - e, jacobian=False).residual) / (2 * h)
    # central differences: error ~ h^2 |f'''| ~ 1e-12, plus rounding ~ eps |r| / h ~ 1e-9
    assert np.abs(J - fd).max() < 1e-7 * max(1.0, np.abs(J).max())


def test_monodromy_of_a_linear_system_is_the_matrix_exponential():
    A = np.array([[-0.1, 2.0, 0.0], [-2.0, -0.1, 0.5], [0.3, 0.0, -1.0]])
    ext = ExtendedSystem(FunctionSystem(lambda x, p: A @ x, 3, ["k"], jac_x=lambda x, p: A),
                         np.array([0.0]), 0)
    T = 1.7
    coll = Collocation(3, 20, 4)
    blocks = coll.assemble(ext, coll.pack(np.zeros((coll.n_nodes, 3)), T, 0.0)).blocks
    # Gauss collocation of degree 4 is a one-step method of order 8: error ~ (T/20)^8
    # e^(|A| T) / 8! ~ 2e-12 (measured 5e-14)
    assert np.abs(coll.monodromy(blocks) - sla.expm(T * A)).max() < 1e-10


def test_adapted_mesh_concentrates_at_a_layer_and_stays_uniform_on_a_circle():
    coll = Collocation(2, 40, 4)
    layer = coll.adapted_mesh(nodes_of(coll, lambda s: np.tanh((s - 0.5) / 0.02),
                                       lambda s: np.zeros_like(s)))
    h = np.diff(layer)
    centre = 0.5 * (layer[:-1] + layer[1:])
    assert abs(centre[np.argmin(h)] - 0.5) < 0.05
    assert h.max() / h.min() > 5
    circle = coll.adapted_mesh(nodes_of(coll, lambda s: np.cos(2 * np.pi * s),
                                        lambda s: np.sin(2 * np.pi * s)))
    # |x^(5)| is constant on a circle: only the estimate's own error moves the mesh
    # (measured 3e-9 relative)
    assert np.abs(np.diff(circle) * 40 - 1).max() < 1e-6
    assert circle[0] == 0.0 and circle[-1] == 1.0


@pytest.mark.parametrize("ncol", [3, 4])
def test_stiff_modes_get_the_stability_function_of_gauss_collocation(ncol):
    """On x' = lam x, m-point Gauss collocation is the Gauss Runge-Kutta method: one interval
    multiplies x by R(lam T h), the (m, m) Pade approximant of e^z. The monodromy of a
    diagonal system is then prod_j R(lam T h_j) on each mode (to rounding: 1e-10): e^(lam T)
    for a resolved mode (|z| <= 0.06: R is e^z to 1e-14); for a stiff one, since
    R(z) = (-1)^m exp(-2 m (m + 1) / |z| + O(|z|^-3)) as z -> -infinity (log R is odd in 1/z,
    as R(z) R(-z) = 1), (-1)^(m ntst) exp(-2 m (m + 1) sum_j 1 / |lam T h_j|) to 1e-14: the
    spurious multiplier, 1e-3 from +-1 here instead of ~0."""
    lam = np.array([-1e6, -3e3, -0.2])
    ext = ExtendedSystem(FunctionSystem(lambda x, p: lam * x, 3, ["k"],
                                        jac_x=lambda x, p: np.diag(lam)), np.array([0.0]), 0)
    coll = Collocation(3, 5, ncol, MESH)
    T = 1.0
    M = coll.monodromy(coll.assemble(ext, coll.pack(np.zeros((coll.n_nodes, 3)), T, 0.0)).blocks)
    predicted = coll.discrete_multipliers(lam, T)
    assert np.abs(np.diag(M) - predicted).max() < 1e-10
    assert abs(predicted[2] - np.exp(-0.2)) < 1e-13               # resolved
    asymptotic = (-1.0) ** (5 * ncol) * np.exp(-2 * ncol * (ncol + 1)
                                               * np.sum(1 / (1e6 * T * coll.h)))
    assert abs(predicted[0] - asymptotic) < 1e-12                 # stiff: near +-1, not ~0
    z = np.array([1e-2, -1e-2, 1e-2j])
    assert np.abs(stability_function(z, ncol) - np.exp(z)).max() < 1e-12
    assert abs(stability_function(np.array([-1e9]), ncol)[0] - (-1.0) ** ncol) < 1e-7


def test_jacobians_are_taken_point_by_point():
    """f, f_x and f_p at one collocation point, then the next: a model that keeps the
    linearisation of its last point (the gear FMU's Jacobian cache) computes it once."""
    calls = []

    def log(kind, fun):
        def call(x, p):
            calls.append((kind, tuple(x)))
            return fun(x, p)
        return call

    f = lambda x, p: np.array([p[0] * x[0] - x[1] * x[0] ** 2, np.sin(x[0])])  # noqa: E731
    system = FunctionSystem(
        log("f", f), 2, ["k"],
        jac_x=log("jac_x", lambda x, p: np.array([[p[0] - 2 * x[0] * x[1], -x[0] ** 2],
                                                  [np.cos(x[0]), 0.0]])),
        jac_p=log("jac_p", lambda x, p: np.array([[x[0]], [0.0]])))
    ext = ExtendedSystem(system, np.array([0.7]), 0)
    coll = Collocation(2, 4, 3)
    coll.assemble(ext, np.random.default_rng(2).standard_normal(coll.size))
    assert [k for k, _ in calls] == ["f", "jac_x", "jac_p"] * (4 * 3)
    assert all(calls[i][1] == calls[i + 1][1] == calls[i + 2][1] for i in range(0, len(calls), 3))
