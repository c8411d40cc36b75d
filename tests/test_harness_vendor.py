"""FMUs this project did not build: OpenModelica exports shipped in the gemseo-fmu 3.1.1 wheel.

They have no directional derivatives (so Jacobians are finite differences), no FMU state,
Co-Simulation next to Model Exchange, and their parameters are inputs or fixed
parameters. The equations below are read off the C sources inside each FMU
(sources/*.c) and the parameter values are the start values of their model descriptions:

MassSpringSystem  m1 v1' = k2 x2 - (k1 + k2) x1,  m2 v2' = k2 x1 - (k2 + k3) x2,  x' = v
MassSpringSubSystem1  (x2 an input)  m1 v1' = k2 x2 - (k1 + k2) x1,  x1' = v1
MassSpringSubSystem2  (x1 an input)  m2 v2' = k2 x1 - (k2 + k3) x2,  x2' = v2
Mass_Damper  s_rel' = v_rel,  m v_rel' = -(f + d v_rel + c (s_rel - s_rel0))
"""
import numpy as np
import pytest

from harness.errors import FmuValidationWarning
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem
from harness.settle import settle

# Forward differences with h = sqrt(eps) * max(|x|, nominal) on these linear models have no
# truncation error; the rounding error eps |f| / h is ~1e-8 relative at worst, much less at
# an equilibrium where f ~ 0 (measured: eigenvalue errors ~1e-15 relative). The bound
# allows the worst case; these eigenvalues are well conditioned (normal or 2x2 matrices).
EIG_RTOL = 1e-8


def start(model, name):
    return float(model.variables[name].start)


def sorted_eigs(values):
    values = np.asarray(values, dtype=complex)
    return values[np.lexsort((values.imag, values.real.round(6)))]


@pytest.fixture
def open_vendor(vendor_fmus):
    opened = []

    def open_(name, **kwargs):
        model = FmuModel(vendor_fmus[name], **kwargs)
        opened.append(model)
        return model
    yield open_
    for model in opened:
        model.close()


def test_mass_spring_system_eigenvalues(open_vendor):
    model = open_vendor("MassSpringSystem")
    system = FmuSystem(model, ["k1", "m2"])
    assert [b.kind for b in system.bindings] == ["input", "input"]
    assert system.state_names == ["_D_outputAlias_v1", "_D_outputAlias_v2",
                                  "_D_outputAlias_x1", "_D_outputAlias_x2"]
    assert system.jacobian_method == "forward"  # providesDirectionalDerivative is false
    k1, k2, k3, m1 = (start(model, n) for n in ("k1", "k2", "k3", "m1"))
    for p in ([k1, start(model, "m2")], [2.5, 0.5]):
        K = np.array([[p[0] + k2, -k2], [-k2, k2 + k3]])
        M = np.diag([m1, p[1]])
        omega2 = np.linalg.eigvals(np.linalg.solve(M, K)).real  # undamped: lambda = +-i omega
        expected = np.concatenate([1j * np.sqrt(omega2), -1j * np.sqrt(omega2)])
        result = settle(system, p)
        np.testing.assert_allclose(result.x, 0.0, atol=1e-12)
        J = system.jac_x(result.x, p)
        np.testing.assert_allclose(sorted_eigs(np.linalg.eigvals(J)), sorted_eigs(expected),
                                   atol=EIG_RTOL * np.sqrt(omega2.max()))


@pytest.mark.parametrize("name, pinned_input, other, solve", [
    # equilibrium x1 = k2 x2 / (k1 + k2), omega^2 = (k1 + k2) / m1
    ("MassSpringSubSystem1", "x2", "k1",
     lambda q: (q["k2"] * q["x2"] / (q["k1"] + q["k2"]), (q["k1"] + q["k2"]) / q["m1"])),
    # equilibrium x2 = k2 x1 / (k2 + k3), omega^2 = (k2 + k3) / m2
    ("MassSpringSubSystem2", "x1", "k3",
     lambda q: (q["k2"] * q["x1"] / (q["k2"] + q["k3"]), (q["k2"] + q["k3"]) / q["m2"])),
])
def test_subsystem_equilibrium_depends_on_its_input(open_vendor, name, pinned_input, other, solve):
    model = open_vendor(name)
    system = FmuSystem(model, [pinned_input, other])
    q = {n: start(model, n) for n in ("k1", "k2", "m1") if n in model.variables}
    q.update({n: start(model, n) for n in ("k2", "k3", "m2") if n in model.variables})
    q[pinned_input], q[other] = 6.0, 2.0  # equilibrium 2, start values 0 and 1
    result = settle(system, [6.0, 2.0])
    x_eq, omega2 = solve(q)
    velocity, position = result.x  # states: v then x (order of <Derivatives>)
    assert abs(position - x_eq) < 1e-9 and abs(velocity) < 1e-9
    assert result.success and result.residual < 1e-9
    # undamped: no simulation would settle it; Newton from the start values does, with no
    # simulated time (the model is linear)
    assert result.t_settle == 0.0 and "Newton from the start values: converged" in result.message
    eigs = np.linalg.eigvals(system.jac_x(result.x, [6.0, 2.0]))
    np.testing.assert_allclose(sorted_eigs(eigs), sorted_eigs([-1j * np.sqrt(omega2), 1j * np.sqrt(omega2)]),
                               atol=EIG_RTOL * np.sqrt(omega2))
    # d(v') / d(input) = k2 / m, by central differences in the input (~1e-10 relative)
    Jp = system.jac_p(result.x, [6.0, 2.0])
    mass = q["m1"] if name.endswith("1") else q["m2"]
    assert Jp[0, 0] == pytest.approx(q["k2"] / mass, rel=1e-8)


def test_mass_damper_loads_with_a_warning_and_settles(vendor_fmus):
    with pytest.warns(FmuValidationWarning, match=r"Mass_Damper\.fmu.*der\(der\(mass\.flange_b\.s\)\)"):
        model = FmuModel(vendor_fmus["Mass_Damper"])
    with model:
        assert model.state_names == ["damper.s_rel", "damper.v_rel"]
        system = FmuSystem(model, ["f"])
        d, c, s0, m, L = (start(model, n) for n in ("damper.d", "spring.c", "spring.s_rel0", "mass.m", "mass.L"))
        f = 500.0
        result = settle(system, [f])
        assert result.settled  # damped: the time simulation itself settles
        s_eq = s0 - f / c
        np.testing.assert_allclose(result.x, [s_eq, 0.0], rtol=0, atol=1e-12)
        zeta = d / (2 * m)
        expected = [-zeta + 1j * np.sqrt(c / m - zeta ** 2), -zeta - 1j * np.sqrt(c / m - zeta ** 2)]
        eigs = np.linalg.eigvals(system.jac_x(result.x, [f]))
        np.testing.assert_allclose(sorted_eigs(eigs), sorted_eigs(expected), rtol=EIG_RTOL)
        # output y = mass.flange_b.s - L/2 = fixed.s0 - s_rel - L/2 (fixed.s0 = 1)
        y = system.outputs(result.x, [f], ["y"])[0]
        assert y == pytest.approx(start(model, "fixed.s0") - s_eq - L / 2, abs=1e-12)
        np.testing.assert_allclose(system.jac_p(result.x, [f])[:, 0], [0.0, -1.0 / m], rtol=1e-8, atol=1e-9)


def test_fixed_parameter_of_a_vendor_fmu(vendor_fmus):
    """spring.c is a fixed parameter: each change is fmi2Reset + initialisation, states kept."""
    with pytest.warns(UserWarning), FmuModel(vendor_fmus["Mass_Damper"]) as model:
        system = FmuSystem(model, ["spring.c", "damper.d"])
        assert [b.kind for b in system.bindings] == ["fixed", "fixed"]
        m = start(model, "mass.m")
        for c, d in ((2e4, 10.0), (400.0, 4.0)):
            result = settle(system, [c, d])
            zeta = d / (2 * m)
            expected = [-zeta + 1j * np.sqrt(c / m - zeta ** 2), -zeta - 1j * np.sqrt(c / m - zeta ** 2)]
            eigs = np.linalg.eigvals(system.jac_x(result.x, [c, d]))
            np.testing.assert_allclose(sorted_eigs(eigs), sorted_eigs(expected), rtol=EIG_RTOL)
        # one reset per change of the parameter vector: c alone, then c and d together
        assert model.counters.resets == 2


def test_start_values_set_fixed_parameters_before_initialisation(vendor_fmus):
    """The cheap route for fixed parameters: set before initialisation, no reset."""
    with pytest.warns(UserWarning), FmuModel(vendor_fmus["Mass_Damper"], start_values={"spring.c": 400.0}) as model:
        system = FmuSystem(model)
        eigs = np.linalg.eigvals(system.jac_x(np.array([1.0, 0.0]), []))
        zeta = start(model, "damper.d") / 2
        np.testing.assert_allclose(sorted_eigs(eigs), sorted_eigs(
            [-zeta + 1j * np.sqrt(400.0 - zeta ** 2), -zeta - 1j * np.sqrt(400.0 - zeta ** 2)]), rtol=EIG_RTOL)
        assert model.counters.resets == 0


def test_preserved_without_fmu_state_support(vendor_fmus):
    """Mass_Damper cannot get/set its FMU state: preserved() restores states and values."""
    with pytest.warns(UserWarning), FmuModel(vendor_fmus["Mass_Damper"]) as model:
        assert not model.can_get_and_set_fmu_state
        model.set({"f": 3.0})
        model.set_states(np.array([0.9, 0.1]))
        with model.preserved():
            model.set({"f": -7.0, "spring.c": 50.0})
            model.set_states(np.array([0.2, -3.0]))
        np.testing.assert_array_equal(model.get_states(), [0.9, 0.1])
        np.testing.assert_array_equal(model.get_real(model.value_references(["f", "spring.c"])), [3.0, 1e4])
