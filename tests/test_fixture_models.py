"""The fixture FMUs of tests/fixtures (Oscillator, SpringChain, Stateless) against their closed
forms, through the low-level harness API only (FmuModel, FmuSystem)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import fmpy
import numpy as np
import pytest

from harness.cosim import CoSimulation
from harness.errors import FmuError
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem

Array = np.ndarray
# Python and the FMU evaluate the same formulas in double precision, perhaps in another order
# (v**3 against v*v*v): they agree to a few ulps, 1e-15 relative, at points chosen so that no
# terms cancel. 1e-12 leaves room for that and still catches any wrong term, sign or factor.
# Dual numbers give derivatives exact to rounding too, so the same holds for the Jacobian;
# atol is 0 throughout, so structural zeros must come out exactly zero.
RTOL = 1e-12
# Forward differences (the FD variants): error ~ h |f''| / 2 + eps |f| / h with
# h = sqrt(eps) * max(|x|, nominal), about 1e-8 of the Jacobian's scale.
FD_RTOL = 1e-6


def oscillator_rhs(x: Array, p: Array) -> Array:
    k, c, c3, m, x0 = p
    pos, v = x
    return np.array([v, (-k * (pos - x0) - c * v - c3 * v ** 3) / m])


def oscillator_jacobian(x: Array, p: Array) -> Array:
    k, c, c3, m, _ = p
    return np.array([[0.0, 1.0], [-k / m, (-c - 3 * c3 * x[1] ** 2) / m]])


def spring_chain_rhs(x: Array, p: Array) -> Array:
    k1, k2, m1, m2 = p
    x1, x2, v1, v2 = x
    return np.array([v1, v2, (-k1 * x1 + k2 * (x2 - x1)) / m1, -k2 * (x2 - x1) / m2])


def spring_chain_jacobian(x: Array, p: Array) -> Array:
    k1, k2, m1, m2 = p
    return np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                     [-(k1 + k2) / m1, k2 / m1, 0.0, 0.0], [k2 / m2, -k2 / m2, 0.0, 0.0]])


@dataclass(frozen=True)
class ClosedForm:
    parameters: list[str]
    defaults: list[float]  # the parameters' start values
    start: list[float]  # the states' start values
    rhs: Callable[[Array, Array], Array]
    jacobian: Callable[[Array, Array], Array]
    points: list[tuple[list[float], list[float]]]  # (x, p), away from the equilibrium


MODELS = {
    "oscillator": ClosedForm(
        ["k", "c", "c3", "m", "x0"], [1.0, 0.5, 0.0, 1.0, 1.0], [0.0, 0.0],
        oscillator_rhs, oscillator_jacobian,
        [([0.3, -0.7], [1.0, 0.5, 0.0, 1.0, 1.0]), ([1.4, 0.9], [2.5, -0.3, 0.8, 1.7, 0.25]),
         ([-1.5, 2.0], [40.0, 3.0, 0.1, 0.2, -2.0])]),
    "spring_chain": ClosedForm(
        ["k1", "k2", "m1", "m2"], [1.0, 1.0, 1.0, 1.0], [0.1, 0.2, 0.0, 0.0],
        spring_chain_rhs, spring_chain_jacobian,
        [([0.3, -0.2, 0.5, -1.1], [1.0, 1.0, 1.0, 1.0]), ([-0.4, 0.6, 1.2, 0.3], [3.0, 0.5, 2.0, 0.25])]),
}
VARIANTS = [f"{name}_{variant}fmu" for name in MODELS for variant in ("", "fd_")]


def open_system(request: pytest.FixtureRequest, fixture: str) -> tuple[FmuModel, FmuSystem, ClosedForm]:
    """The model behind the fixture `fixture`, as a system of its closed form's parameters."""
    form = MODELS[fixture.removesuffix("_fmu").removesuffix("_fd")]
    model = FmuModel(request.getfixturevalue(fixture))
    request.addfinalizer(model.close)
    return model, FmuSystem(model, form.parameters), form


def assert_same_spectrum(computed: Array, expected: list[complex], atol: float) -> None:
    assert len(computed) == len(expected)
    for lam in expected:
        assert np.min(np.abs(computed - lam)) <= atol, (computed, expected)


@pytest.mark.parametrize("fixture", VARIANTS)
def test_start_values_are_the_documented_ones(request, fixture):
    model, system, form = open_system(request, fixture)
    np.testing.assert_array_equal(model.initial_states, form.start)
    np.testing.assert_array_equal(system.p0, form.defaults)


@pytest.mark.parametrize("fixture", VARIANTS)
def test_derivatives_match_the_closed_form(request, fixture):
    _, system, form = open_system(request, fixture)
    for x, p in form.points:
        np.testing.assert_allclose(system.f(x, p), form.rhs(np.array(x), np.array(p)), rtol=RTOL, atol=0)


@pytest.mark.parametrize("fixture", ["oscillator_fmu", "spring_chain_fmu"])
def test_exact_jacobian_matches_the_closed_form(request, fixture):
    _, system, form = open_system(request, fixture)
    assert system.jacobian_method == "directional"
    for x, p in form.points:
        np.testing.assert_allclose(system.jac_x(x, p), form.jacobian(np.array(x), np.array(p)),
                                   rtol=RTOL, atol=0)


@pytest.mark.parametrize("fixture", ["oscillator_fd_fmu", "spring_chain_fd_fmu"])
def test_fd_variant_has_no_directional_derivatives(request, fixture):
    md = fmpy.read_model_description(str(request.getfixturevalue(fixture)))
    assert md.modelExchange.providesDirectionalDerivative is False
    assert md.coSimulation.providesDirectionalDerivative is False
    model, system, form = open_system(request, fixture)
    assert not model.provides_directional_derivative and system.jacobian_method == "forward"
    for x, p in form.points:
        J = form.jacobian(np.array(x), np.array(p))
        np.testing.assert_allclose(system.jac_x(x, p), J, rtol=0, atol=FD_RTOL * np.abs(J).max())


@pytest.mark.parametrize("fixture", ["oscillator_fmu", "spring_chain_fmu"])
def test_directional_variant_says_so(request, fixture):
    md = fmpy.read_model_description(str(request.getfixturevalue(fixture)))
    assert md.modelExchange.providesDirectionalDerivative is True


@pytest.mark.parametrize("fixture", [*VARIANTS, "stateless_fmu"])
def test_model_description_is_valid(request, fixture):
    fmpy.read_model_description(str(request.getfixturevalue(fixture)), validate=True,
                                validate_variable_names=True, validate_model_structure=True)


@pytest.mark.parametrize("c", [0.5, 0.0, -0.3, 3.0])  # underdamped, Hopf point, unstable, overdamped
def test_oscillator_equilibrium_and_eigenvalues(request, c):
    _, system, _ = open_system(request, "oscillator_fmu")
    k, c3, m, x0 = 2.0, 0.4, 0.5, 0.7
    p, x = [k, c, c3, m, x0], [x0, 0.0]
    np.testing.assert_array_equal(system.f(x, p), [0.0, 0.0])
    J = system.jac_x(x, p)
    root = np.sqrt(complex(c * c - 4 * k * m))
    # eigenvalues of a 2 x 2 matrix, accurate to eps times its norm
    assert_same_spectrum(np.linalg.eigvals(J), [(-c + root) / (2 * m), (-c - root) / (2 * m)],
                         atol=RTOL * np.linalg.norm(J))


@pytest.mark.parametrize("p", [[1.0, 1.0, 1.0, 1.0], [3.0, 0.5, 2.0, 0.25], [0.01, 100.0, 5.0, 0.2]])
def test_spring_chain_is_neutral(request, p):
    _, system, _ = open_system(request, "spring_chain_fmu")
    k1, k2, m1, m2 = p
    J = system.jac_x(np.zeros(4), p)
    # omega^2: the eigenvalues of M^-1 K, roots of w^4 - b w^2 + q; the smaller one by Vieta,
    # without the cancellation of b - sqrt(b^2 - 4 q)
    b, q = (k1 + k2) / m1 + k2 / m2, k1 * k2 / (m1 * m2)
    larger = (b + np.sqrt(b * b - 4 * q)) / 2
    omega2 = [larger, q / larger]
    expected = [s * 1j * np.sqrt(w2) for w2 in omega2 for s in (1.0, -1.0)]
    assert_same_spectrum(np.linalg.eigvals(J), expected, atol=RTOL * np.linalg.norm(J))


def test_stateless_model_has_no_states_and_y_is_2a(stateless_fmu):
    with FmuModel(stateless_fmu) as model:
        assert model.n_states == 0 and model.state_names == []
        assert model.get_states().shape == model.get_derivatives().shape == (0,)  # nx = 0 calls
        y = model.value_references(["y"])
        assert model.get_real(y).tolist() == [2.0]  # a = 1 by default
        for a in [3.0, -0.25]:
            model.set_tunable(["a"], [a])
            assert model.get_real(y).tolist() == [2 * a]  # exact: times 2
        # a system without states is refused up front, not failed on later
        with pytest.raises(FmuError, match="no continuous states"):
            FmuSystem(model, ["a"])


def test_stateless_model_steps_in_co_simulation(stateless_fmu):
    # fmi2DoStep with no states only advances time (CVODE cannot take zero equations)
    with CoSimulation(stateless_fmu, {"a": 2.5}, ["y"], dt=0.25, tolerance=1e-8) as run:
        run.advance(1.0)
        np.testing.assert_array_equal(run.t, [0.0, 0.25, 0.5, 0.75, 1.0])
        np.testing.assert_array_equal(run.y, [[5.0] * 5])
