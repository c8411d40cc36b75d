"""FmuModel and FmuSystem on TrailingWheel.fmu, checked against the hand-written equations."""
import logging
import warnings
from pathlib import Path

import numpy as np
import pytest

from harness.errors import FmiCallError, SlowBindingWarning
from harness.fmi.fmu import FmuModel, Mode
from harness.fmi.system import FmuSystem, JacobianOptions

CACHE = Path(__file__).parent / ".cache"
# Points away from the equilibrium, so that every term of the equations matters.
POINTS = [np.array([0.01, 0.2, 30.0]), np.array([-0.3, -1.5, -800.0]), np.array([0.7, 3.0, 5e3])]


@pytest.fixture
def model(trailing_wheel_fmu):
    with FmuModel(trailing_wheel_fmu) as m:
        yield m


def test_states_and_nominals_come_from_the_model_description(model):
    assert model.state_names == ["psi", "psi_dot", "Fy"]
    assert model.derivative_names == ["der(psi)", "der(psi_dot)", "der(Fy)"]
    np.testing.assert_array_equal(model.nominals, [0.1, 1.0, 1000.0])
    np.testing.assert_array_equal(model.initial_states, [0.05, 0.0, 0.0])  # start values
    assert model.mode == Mode.CONTINUOUS
    assert model.provides_directional_derivative and model.can_get_and_set_fmu_state


@pytest.mark.parametrize("V", [0.5, 3.0, 20.0, 80.0])
def test_f_matches_the_equations(model, trailing_wheel, V):
    system = FmuSystem(model, ["V"])
    for x in POINTS:
        # rounding only: the FMU evaluates the same expressions in double precision
        np.testing.assert_allclose(system.f(x, [V]), trailing_wheel.rhs(x, V=V), rtol=1e-13, atol=1e-9)


def test_several_bound_parameters_in_order(model, trailing_wheel):
    system = FmuSystem(model, ["V", "c", "Iz"])
    assert system.parameter_names == ["V", "c", "Iz"]
    np.testing.assert_array_equal(system.p0, [3.0, 7.0, 1.0])  # start values
    x = POINTS[1]
    np.testing.assert_allclose(system.f(x, [12.0, 2.5, 0.8]),
                               trailing_wheel.rhs(x, V=12.0, c=2.5, Iz=0.8), rtol=1e-13)


def test_parameters_are_pushed_only_when_they_change(model):
    system = FmuSystem(model, ["V", "k"])
    before = model.counters.event_mode
    for _ in range(5):
        system.f(POINTS[0], [5.0, 2000.0])
    assert model.counters.event_mode - before == 1  # one Event Mode round trip for V
    system.f(POINTS[0], [5.0, 2100.0])
    assert model.counters.event_mode - before == 2
    assert model.counters.f == 6


def test_exact_jacobian_matches_the_hand_derived_one(model, trailing_wheel):
    system = FmuSystem(model, ["V"])
    assert system.jacobian_method == "directional"
    before = model.counters.directional
    for x in POINTS:
        J = system.jac_x(x, [10.0])
        np.testing.assert_allclose(J, trailing_wheel.jacobian(x, V=10.0), rtol=1e-12, atol=1e-9)
    assert model.counters.directional - before == 3 * 3  # one call per column


@pytest.mark.parametrize("method, rtol", [
    # forward: error ~ h |f''| / 2 + eps |f| / h with h = sqrt(eps) * max(|x|, nominal), i.e.
    # ~1e-8 relative (measured 3e-9 .. 2.5e-8 at these points)
    ("forward", 1e-6),
    # central: error ~ h^2 |f'''| / 6 + eps |f| / h with h = cbrt(eps) * max(|x|, nominal),
    # i.e. ~1e-10 (measured 3e-12 .. 8e-11)
    ("central", 1e-9),
])
def test_finite_difference_jacobians_agree_with_the_exact_one(model, method, rtol):
    exact = FmuSystem(model, ["V"])
    fd = FmuSystem(model, ["V"], jacobian=JacobianOptions(method=method))
    for x in POINTS:
        Je, Jf = exact.jac_x(x, [10.0]), fd.jac_x(x, [10.0])
        # compared column by column against each column's scale, as the FD error is relative
        scale = np.abs(Je).max(axis=0)
        assert np.max(np.abs(Jf - Je) / scale) < rtol


def test_jac_p_by_central_differences_matches_the_hand_derivative(model, trailing_wheel):
    system = FmuSystem(model, ["V", "e"])
    psi, w, Fy = x = POINTS[2]
    q = trailing_wheel.params(V=10.0)
    Jp = system.jac_p(x, [10.0, 0.1])
    dV = [0.0, 0.0, (q["Cfa"] * np.sin(psi) - np.cos(psi) * Fy) / q["sigma"]]
    de = [0.0, -Fy / q["Iz"], q["Cfa"] * w / q["sigma"]]
    # central differences, step cbrt(eps) * max(|p|, 1): error ~ eps^(2/3) |f| / |df/dp| ~ 1e-9
    np.testing.assert_allclose(Jp, np.column_stack([dV, de]), rtol=1e-7, atol=1e-9)


def test_linearise_many_is_f_jac_x_and_jac_p_point_by_point(model, trailing_wheel):
    """The batch a periodic orbit's collocation asks for: the same numbers as the calls one
    point at a time (TrailingWheel has no inner solver, so to the bit), the f_p columns by
    central differences matching the hand derivative as jac_p's do, and the calls counted."""
    system = FmuSystem(model, ["V", "e"])
    X, p = np.array(POINTS), np.array([10.0, 0.1])
    before = model.counters.f, model.counters.jac_x, model.counters.jac_p
    F, A, P = system.linearise_many(X, p)
    assert (model.counters.f - before[0], model.counters.jac_x - before[1],
            model.counters.jac_p - before[2]) == (3, 3, 3)
    assert F.shape == (3, 3) and A.shape == (3, 3, 3) and P.shape == (3, 3, 2)
    for k, x in enumerate(X):
        assert np.array_equal(F[k], system.f(x, p)) and np.array_equal(A[k], system.jac_x(x, p))
        np.testing.assert_array_equal(P[k], system.jac_p(x, p))
    psi, w, Fy = X[2]
    q = trailing_wheel.params(V=10.0)
    dV = [0.0, 0.0, (q["Cfa"] * np.sin(psi) - np.cos(psi) * Fy) / q["sigma"]]
    np.testing.assert_allclose(P[2, :, 0], dV, rtol=1e-7, atol=1e-9)
    assert system.linearise_many(X[:0], p)[0].shape == (0, 3)


def test_pinned_state_leaves_the_state_vector(model, trailing_wheel):
    """Pinning psi (as the paper pinned the runway velocity): x = (psi_dot, Fy), psi from p."""
    system = FmuSystem(model, ["V", "psi"])
    assert system.n == 2 and system.state_names == ["psi_dot", "Fy"]
    assert [b.kind for b in system.bindings] == ["tunable", "state"]
    full = np.array([0.2, -1.0, 400.0])
    np.testing.assert_allclose(system.f(full[1:], [8.0, 0.2]), trailing_wheel.rhs(full, V=8.0)[1:],
                               rtol=1e-13)
    J = trailing_wheel.jacobian(full, V=8.0)
    np.testing.assert_allclose(system.jac_x(full[1:], [8.0, 0.2]), J[1:, 1:], rtol=1e-12)
    # d f / d psi is exact too: a directional derivative with respect to a state
    np.testing.assert_allclose(system.jac_p(full[1:], [8.0, 0.2])[:, 1], J[1:, 0], rtol=1e-12)


def test_fixed_binding_resets_keeps_states_and_warns(model, trailing_wheel):
    """k is tunable; bound as 'fixed' it takes the fmi2Reset + re-initialisation route."""
    with pytest.warns(SlowBindingWarning, match="'k'.*resets and re-initialises"):
        system = FmuSystem(model, ["k"], kinds={"k": "fixed"})
    model.set_states(POINTS[1])
    resets = model.counters.resets
    x = POINTS[2]
    np.testing.assert_allclose(system.f(x, [3000.0]), trailing_wheel.rhs(x, k=3000.0), rtol=1e-13)
    assert model.counters.resets == resets + 1
    system.f(x, [3000.0])
    assert model.counters.resets == resets + 1  # unchanged value: no reset


def test_fixed_route_keeps_the_current_states(model):
    model.set_states(POINTS[1])
    model.set_fixed(["c"], [9.0])
    np.testing.assert_array_equal(model.get_states(), POINTS[1])
    np.testing.assert_array_equal(model.initial_states, [0.05, 0.0, 0.0])


def test_outputs_at_a_point(model):
    system = FmuSystem(model, ["e"])
    x = POINTS[1]
    np.testing.assert_allclose(system.outputs(x, [0.25], ["Mz", "e", "psi"]),
                               [-0.25 * x[2], 0.25, x[0]], rtol=1e-15)


def test_fmu_state_is_saved_and_restored(model, trailing_wheel):
    model.set({"V": 7.0})
    model.set_states(POINTS[0])
    with model.preserved():
        model.set({"V": 30.0})
        model.set_states(POINTS[2])
    np.testing.assert_array_equal(model.get_states(), POINTS[0])
    assert model.get_real(model.value_references(["V"]))[0] == 7.0
    # the harness's record of accepted values is restored too: V = 30 is pushed again
    np.testing.assert_allclose(FmuSystem(model, ["V"]).f(POINTS[2], [30.0]),
                               trailing_wheel.rhs(POINTS[2], V=30.0), rtol=1e-13)


def test_refused_value_raises_with_the_log_and_the_instance_recovers(model, trailing_wheel, caplog):
    """Iz = -1 is out of range: fmi2SetReal in Event Mode returns fmi2Error with a message."""
    system = FmuSystem(model, ["Iz"])
    with caplog.at_level(logging.ERROR, logger="harness.fmu"):
        with pytest.raises(FmiCallError) as info:
            system.f(POINTS[0], [-1.0])
    message = str(info.value)
    assert "TrailingWheel.fmu" in message and "'Iz'" in message and "fmi2Error" in message
    assert "Iz = -1 is outside its range" in message
    assert info.value.log and any("outside its range" in r.getMessage() for r in caplog.records)
    # After fmi2Error the standard allows only reset: the next call resets, re-initialises
    # with the accepted values (Iz = 1 kept) and works.
    np.testing.assert_allclose(system.f(POINTS[0], [1.0]), trailing_wheel.rhs(POINTS[0]), rtol=1e-13)
    assert model.counters.resets == 1


def test_tunable_parameter_in_continuous_time_mode_is_refused_by_the_fmu(model):
    """Bypasses the harness's dispatch (set_inputs does not route) to show that the FMU
    enforces the mode rules and that its fmi2Error arrives with the logged reason."""
    with pytest.raises(FmiCallError, match="Continuous-Time Mode: V is a tunable parameter"):
        model.set_inputs(["V"], [5.0])
    model.set({"V": 5.0})  # the right route: Event Mode
    assert model.get_real(model.value_references(["V"]))[0] == 5.0


def test_thousands_of_calls_on_one_instance(model):
    system = FmuSystem(model, ["V"])
    x = POINTS[0]
    ref = system.f(x, [3.0])
    for _ in range(3000):
        out = system.f(x, [3.0])
    np.testing.assert_array_equal(out, ref)
    assert model.counters.derivatives >= 3001


def test_close_removes_the_extraction_folder(trailing_wheel_fmu):
    model = FmuModel(trailing_wheel_fmu)
    folder = model.unzip_directory
    assert (folder / "modelDescription.xml").is_file()
    model.close()
    assert not folder.exists() and model.mode == Mode.CLOSED
    model.close()  # idempotent


def test_extracted_folder_is_used_in_place(trailing_wheel_fmu, tmp_path, trailing_wheel):
    import zipfile
    with zipfile.ZipFile(trailing_wheel_fmu) as zf:
        zf.extractall(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # our own FMU passes fmpy's strict validation
        with FmuModel(tmp_path) as m:
            assert m.unzip_directory == tmp_path
            np.testing.assert_allclose(FmuSystem(m).f(POINTS[0], []), trailing_wheel.rhs(POINTS[0]),
                                       rtol=1e-13)
    assert (tmp_path / "modelDescription.xml").exists()  # the user's folder is left alone


def test_fmu_system_is_a_continuation_system(model, trailing_wheel):
    """The contract with continuation/: the Protocol, and its ExtendedSystem on top of ours."""
    from continuation.system import ExtendedSystem, System

    system = FmuSystem(model, ["V", "c"])
    assert isinstance(system, System)
    extended = ExtendedSystem(system, np.array([3.0, 7.0]), index=0)
    u = np.append(POINTS[0], 10.0)  # (x, V)
    H_u = extended.H_u(u)
    assert H_u.shape == (3, 4)
    np.testing.assert_allclose(H_u[:, :3], trailing_wheel.jacobian(POINTS[0], V=10.0), rtol=1e-12)


@pytest.mark.parametrize("c", [1e-7, 0.5])
def test_parameter_differences_stay_in_the_declared_range(c):
    """Faulty.fmu declares c >= 0 and refuses less (x2' = -k x1 - c x2, so df/dc = (0, -x2)).
    At c = 1e-7 the central step (6e-6) would leave the range: the column is a forward
    difference then (step 1.5e-8, exact here up to rounding, f being linear in c); at
    c = 0.5 it stays central. jac_p and linearise_many alike, never asking for c < 0."""
    from fixtures.faulty_fmu import faulty_fmu

    from harness.fmi.bindings import resolve_bindings

    with FmuModel(faulty_fmu(CACHE)) as faulty:
        assert resolve_bindings(faulty, ["c"])[0].lower == 0.0
        system = FmuSystem(faulty, ["c"])
        x = np.array([0.3, 0.7])
        np.testing.assert_allclose(system.jac_p(x, [c])[:, 0], [0.0, -0.7], rtol=1e-7, atol=1e-9)
        P = system.linearise_many(np.array([x, 2 * x]), np.array([c]))[2]
        np.testing.assert_allclose(P[:, :, 0], [[0.0, -0.7], [0.0, -1.4]], rtol=1e-7, atol=1e-9)


def test_a_branch_stops_at_its_parameter_s_declared_range(tmp_path, capsys):
    """Faulty.fmu declares c >= 0: a branch asked from 0.5 to -0.5 ends at c = 0 on that bound
    (UZ, success) with a warning saying so, where the FMU would refuse the values below
    (before: 'corrector failed at the minimum step', the FMU's refusal in its log)."""
    import json

    from fixtures.faulty_fmu import faulty_fmu

    from harness.cli import main

    fmu = faulty_fmu(CACHE)
    assert main(["-q", "--figures", "none", "continue", str(fmu), "--param", "c", "--start",
                 "0.5", "--stop", "-0.5", "--no-isolate", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "c is declared within [0, inf]: the branch from 0.5 to -0.5 stops at that range" in err
    doc = json.loads((tmp_path / "branch.json").read_text())
    p = [pt["p"] for pt in doc["points"]]
    assert min(p) == 0.0 and p[-1] == 0.0 and doc["points"][-1]["label"] == "UZ"
    assert doc["diagnostics"]["success"]
