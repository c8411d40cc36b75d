"""The FMU call path: f and the Jacobians through the compiled loops of harness.fmi.fastcall
against the same through Python, finite differences with column groups against one state at a
time, on BrusselatorChain.fmu (tests/fixtures/brusselator_chain: 80 states, no directional
derivatives, its dependencies declared) and on FMUs with directional derivatives or faults.

Both paths take the same steps at the same points in the same order, and each row of a grouped
difference sees the step of the one column it depends on, with every other state it depends
on unchanged; the FMU computes each derivative from those values alone. So the Jacobians are
not just equal to the finite differences' accuracy but equal to the last bit, and so are the
branches continued with them.
"""
from __future__ import annotations

import logging
from ctypes import CFUNCTYPE, POINTER, c_double, c_int, c_size_t, c_void_p, cast
from pathlib import Path

import numpy as np
import pytest
from fixtures.brusselator_chain import CELLS, DU, DV, HOPF_B, A, brusselator_chain_fmu, dependencies
from fixtures.faulty_fmu import faulty_fmu

from continuation import Branch, continue_equilibrium
from harness.analysis import BranchRequest, continuation_options, measure_noise
from harness.errors import FmiCallError, NonFiniteError
from harness.fmi import fastcall
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem, JacobianOptions
from harness.settle import settle

CACHE = Path(__file__).parent / ".cache"
EPS = np.finfo(float).eps
PATHS = {"compiled": JacobianOptions(), "python": JacobianOptions(compiled=False)}


@pytest.fixture(scope="module")
def chain_fmu() -> Path:
    return brusselator_chain_fmu(CACHE)


@pytest.fixture
def chain(chain_fmu: Path):
    with FmuModel(chain_fmu, start_values={"B": 3.0}) as model:
        yield model


def chain_jacobian(x: np.ndarray, B: float) -> np.ndarray:
    """df/dx of brusselator_chain.cpp, states interleaved u[1], v[1], u[2], ..."""
    u, v = x[0::2], x[1::2]
    laplacian = (np.diag(np.r_[-1.0, -2.0 * np.ones(CELLS - 2), -1.0])  # no flux at the ends
                 + np.eye(CELLS, k=1) + np.eye(CELLS, k=-1))
    J = np.zeros((2 * CELLS, 2 * CELLS))
    J[0::2, 0::2] = np.diag(-(B + 1) + 2 * u * v) + DU * laplacian
    J[0::2, 1::2] = np.diag(u * u)
    J[1::2, 0::2] = np.diag(B - 2 * u * v)
    J[1::2, 1::2] = np.diag(-u * u) + DV * laplacian
    return J


def off_equilibrium(seed: int = 3) -> np.ndarray:
    """A state with no two cells alike, so that no entry of the Jacobian vanishes by accident."""
    rng = np.random.default_rng(seed)
    u, v = A + 0.3 * rng.standard_normal(CELLS), 1.5 + 0.3 * rng.standard_normal(CELLS)
    return np.ravel(np.column_stack([u, v]))


def test_the_library_ships_and_is_used_by_default(chain):
    assert fastcall.unavailable() == ""
    assert FmuSystem(chain, ["B"]).call_path == "compiled loops (harness.fastcall)"
    assert FmuSystem(chain, ["B"], jacobian=PATHS["python"]).call_path == "python: compiled=False"


def test_declared_dependencies_give_four_column_groups(chain):
    """Each derivative depends on 4 states (3 at the ends), so no fewer than 4 groups of
    structurally orthogonal columns can do; the greedy colouring finds 4, against 80 columns."""
    deps = chain.state_dependencies()
    assert [[chain.state_names[j] for j in d] for d in deps] == \
        [sorted(dependencies(s), key=chain.state_names.index) for s in chain.state_names]
    groups = FmuSystem(chain, ["B"]).column_groups
    assert groups.count == 4 and groups.pattern.sum() == sum(map(len, deps)) == 4 * 80 - 4
    for g in range(groups.count):  # no row has two entries in a group's columns
        assert groups.pattern[:, groups.group == g].sum(axis=1).max() == 1
    assert FmuSystem(chain, ["B"], jacobian=JacobianOptions(column_groups=False)).column_groups.count == 80


def test_without_declared_dependencies_each_column_is_a_group(trailing_wheel_fmu):
    with FmuModel(trailing_wheel_fmu) as model:  # fmubif's model-description writer declares none
        assert model.state_dependencies() == [None] * 3
        assert FmuSystem(model, ["V"]).column_groups.count == 3


@pytest.mark.parametrize("method, calls, dense_calls",
                         [("forward", 1 + 4, 1 + 80), ("central", 2 * 4, 2 * 80)])
def test_jacobians_are_the_same_on_both_paths_grouped_or_not(chain, method, calls, dense_calls):
    """Compiled or Python, grouped or one state at a time: the same matrix to the last bit
    (see the module doc), within the finite differences' own error of the closed form, and
    the derivative calls counted: one per group instead of one per state."""
    x, p = off_equilibrium(), np.array([3.0])
    jacobians = {}
    for path, options in PATHS.items():
        for grouped in (True, False):
            system = FmuSystem(chain, ["B"], jacobian=JacobianOptions(
                method=method, column_groups=grouped, compiled=options.compiled))
            before = chain.counters.copy()
            jacobians[path, grouped] = system.jac_x(x, p)
            assert chain.counters.since(before)["derivatives"] == (calls if grouped else dense_calls)
            assert chain.counters.since(before)["jac_x"] == 1
    first = jacobians["compiled", True]
    assert all(np.array_equal(J, first) for J in jacobians.values())
    # Rounding dominates the error: the exchange terms Du (u[i-1] - 2 u[i] + u[i+1]) come from
    # values ~ 10, to eps Du 10, divided by the step h = rel max(|x|, 1) ~ 2.5 rel (measured:
    # 3e-6 forward, 3e-9 central; the truncation error h |f''| / 2 ~ 1e-7 forward).
    rel = np.sqrt(EPS) if method == "forward" else np.cbrt(EPS)
    assert np.max(np.abs(first - chain_jacobian(x, 3.0))) < EPS * DU * 10 / (2.5 * rel)
    assert np.array_equal(first == 0, chain_jacobian(x, 3.0) == 0)  # the structural zeros exactly


def test_a_pinned_state_leaves_rows_and_columns_on_both_paths(chain):
    x = np.delete(off_equilibrium(), 0)
    p = np.array([3.0, off_equilibrium()[0]])  # B, and u[1] pinned
    J = {path: FmuSystem(chain, ["B", "u[1]"], jacobian=options).jac_x(x, p)
         for path, options in PATHS.items()}
    dense = FmuSystem(chain, ["B", "u[1]"], jacobian=JacobianOptions(column_groups=False)).jac_x(x, p)
    assert J["compiled"].shape == (79, 79)
    assert np.array_equal(J["compiled"], J["python"]) and np.array_equal(J["compiled"], dense)
    np.testing.assert_allclose(J["compiled"], chain_jacobian(off_equilibrium(), 3.0)[1:, 1:], atol=1e-5)


def test_f_and_counters_are_the_same_on_both_paths(chain):
    x, p = off_equilibrium(), np.array([3.0])
    values, counts = {}, {}
    for path, options in PATHS.items():
        system = FmuSystem(chain, ["B"], jacobian=options)
        before = chain.counters.copy()
        values[path] = [system.f(x, p), system.jac_p(x, p), system.jac_x(x, p)]
        counts[path] = chain.counters.since(before)
    assert all(np.array_equal(a, b) for a, b in zip(values["compiled"], values["python"]))
    assert counts["compiled"] == counts["python"]
    assert counts["compiled"]["derivatives"] == 1 + 2 + 5 and counts["compiled"]["f"] == 1


def chain_branch(fmu: Path, options: JacobianOptions) -> tuple[Branch, FmuSystem]:
    """The branch in B from 2 to 6 as harness.analysis.run_branch computes it, with `options`."""
    request = BranchRequest(fmu, "B", 2.0, 6.0)
    with FmuModel(fmu, start_values={"B": request.start}) as model:
        system = FmuSystem(model, ["B"], jacobian=options)
        eq = settle(system, [request.start])
        floor = measure_noise(system, eq.x, np.array([request.start]))
        options = continuation_options(request, floor)
        return continue_equilibrium(system, eq.x, [request.start], options), system


@pytest.mark.parametrize("path", PATHS)
def test_the_hopf_point_at_the_closed_form(chain_fmu, path):
    """Central differences (Jacobian error ~ eps^(2/3)): the uniform mode's Hopf point at
    B = 1 + A^2, omega = A, to 1e-8 relative, alone on the branch."""
    options = JacobianOptions(method="central", compiled=PATHS[path].compiled)
    branch, _ = chain_branch(chain_fmu, options)
    (hb,) = branch.special_of("HB")
    assert hb.p == pytest.approx(HOPF_B, rel=1e-8)
    assert hb.omega == pytest.approx(A, rel=1e-8)
    np.testing.assert_allclose(hb.x, np.tile([A, HOPF_B / A], CELLS), rtol=1e-8)


def test_forward_difference_branches_are_the_same_on_both_paths(chain_fmu):
    """The default for an FMU without directional derivatives: forward differences, whose
    Jacobian errs by about the relative step sqrt(eps), and so does the Hopf point."""
    (compiled, system), (python, _) = (chain_branch(chain_fmu, options) for options in PATHS.values())
    assert system.jacobian_method == "forward"
    assert [pt.p for pt in compiled.points] == [pt.p for pt in python.points]
    assert all(np.array_equal(a.x, b.x) for a, b in zip(compiled.points, python.points))
    (hb,) = compiled.special_of("HB")
    assert hb.p == python.special_of("HB")[0].p
    assert hb.p == pytest.approx(HOPF_B, rel=2 * np.sqrt(EPS))


def test_directional_jacobians_are_the_same_on_both_paths(trailing_wheel_fmu):
    """Directional derivatives for the free states' columns and for a pinned state's."""
    with FmuModel(trailing_wheel_fmu) as model:
        pinned = model.state_names[2]
        x, p = np.array([0.01, 0.2]), np.array([5.0, 30.0])  # V and the pinned state
        results = {}
        for path, options in PATHS.items():
            system = FmuSystem(model, ["V", pinned], jacobian=options)
            before = model.counters.copy()
            results[path] = system.jac_x(x, p), system.jac_p(x, p)
            assert model.counters.since(before)["directional"] == 2 + 1
        assert all(np.array_equal(a, b) for a, b in zip(results["compiled"], results["python"]))


def test_a_compiled_loop_is_announced_once_to_the_call_hook(trailing_wheel_fmu):
    """The isolation worker's hook names the FMI function of the loop (the one that evaluates
    the model), once per loop."""
    calls: list[str] = []
    with FmuModel(trailing_wheel_fmu, call_hook=calls.append) as model:
        forward = FmuSystem(model, ["V"], jacobian=JacobianOptions(method="forward"))
        directional = FmuSystem(model, ["V"])
        x, p = forward.start_state(forward.p0), forward.p0
        calls.clear()
        forward.jac_x(x, p)
        assert calls == ["fmi2GetDerivatives"]  # 4 states set and derivatives got, one loop
        calls.clear()
        directional.jac_x(x, p)
        assert calls == ["fmi2SetContinuousStates", "fmi2GetDirectionalDerivative"]


@pytest.mark.parametrize("path", PATHS)
def test_a_failure_inside_a_compiled_jacobian_carries_the_fmu_log(path):
    """fmi2Error at the third point of a forward difference (evaluation 4, after the
    initialisation's): the same FmiCallError as from Python, naming the loop's point."""
    with FmuModel(faulty_fmu(CACHE), start_values={"fault": 5, "fault_at": 4}) as model:
        options = JacobianOptions(method="forward", compiled=PATHS[path].compiled)
        system = FmuSystem(model, ["k"], jacobian=options)
        with pytest.raises(FmiCallError) as info:
            system.jac_x(np.array([1.0, 0.0]), np.array([4.0]))
        assert info.value.function == "fmi2GetDerivatives"
        assert info.value.log == ["[logStatusError] injected failure at evaluation 4"]
        assert ("state vector 3 of 3 in one compiled loop" in str(info.value)) == (path == "compiled")
        assert model.counters.derivatives == 3


def test_non_finite_derivatives_stop_a_compiled_loop_naming_the_variable(trailing_wheel_fmu, monkeypatch):
    """The compiled loop's own check of what the FMU returns: its fmi2GetDerivatives is
    replaced by a callback that calls the FMU's and puts NaN into der(psi_dot) at the third
    point of a forward difference (TrailingWheel answers fmi2Error itself instead)."""
    signature = CFUNCTYPE(c_int, c_void_p, POINTER(c_double), c_size_t)
    with FmuModel(trailing_wheel_fmu) as model:
        system = FmuSystem(model, ["V"], jacobian=JacobianOptions(method="forward"))
        real = signature(model.fmi_function("fmi2GetDerivatives"))
        calls = []

        def poisoned(component, dx, nx):
            status = real(component, dx, nx)
            calls.append(status)
            if len(calls) == 3:
                dx[1] = np.nan
            return status

        callback = signature(poisoned)
        monkeypatch.setattr(system._compiled, "_get_derivatives", cast(callback, c_void_p).value)
        with pytest.raises(NonFiniteError) as info:
            system.jac_x(np.array([0.01, 0.0, 0.0]), [3.0])
        message = str(info.value)
        assert "TrailingWheel.fmu: variable 'psi_dot': non-finite derivatives" in message
        assert "V=3" in message and "psi=0.01" in message
        assert len(calls) == model.counters.derivatives == 3  # the loop stopped there


def test_without_the_library_the_python_path_says_why(chain, monkeypatch, caplog):
    x = off_equilibrium()
    compiled = FmuSystem(chain, ["B"]).jac_x(x, [3.0])
    monkeypatch.setenv(fastcall.ENV, "/nonexistent/libfmubif_fastcall.so")
    fastcall._load.cache_clear()
    try:
        with caplog.at_level(logging.WARNING, logger="harness.fastcall"):
            system = FmuSystem(chain, ["B"])
        assert system.call_path.startswith("python: cannot load /nonexistent/libfmubif_fastcall.so")
        assert any("compiled FMI loops unavailable" in r.getMessage() for r in caplog.records)
        assert np.array_equal(system.jac_x(x, [3.0]), compiled)
    finally:
        monkeypatch.delenv(fastcall.ENV)
        fastcall._load.cache_clear()


def test_a_vendor_fmu_with_declared_dependencies(vendor_fmus):
    """OpenModelica declares dependencies: MassSpringSystem's 4 columns fall into 2 groups."""
    with FmuModel(vendor_fmus["MassSpringSystem"]) as model:
        grouped = FmuSystem(model, ["k1"])
        dense = FmuSystem(model, ["k1"], jacobian=JacobianOptions(column_groups=False, compiled=False))
        x, p = np.array([0.1, -0.2, 0.3, 0.4]), grouped.p0
        assert grouped.column_groups.count == 2
        assert np.array_equal(grouped.jac_x(x, p), dense.jac_x(x, p))


def test_linearise_many_is_the_same_on_both_paths(trailing_wheel_fmu):
    """f, f_x and f_p at many points (a periodic orbit's collocation points): the compiled
    loop over every point's states and seeds gives the Python path's numbers to the bit,
    with the same counts."""
    with FmuModel(trailing_wheel_fmu) as model:
        pinned = model.state_names[2]
        X = np.array([[0.01, 0.2], [-0.3, -1.5], [0.7, 3.0]])
        p = np.array([5.0, 30.0])  # V (finite differences) and the pinned state (a seed)
        results, calls = {}, {}
        for path, options in PATHS.items():
            system = FmuSystem(model, ["V", pinned], jacobian=options)
            before = model.counters.copy()
            results[path] = system.linearise_many(X, p)
            calls[path] = model.counters.since(before)
        assert all(np.array_equal(a, b) for a, b in zip(results["compiled"], results["python"]))
        assert calls["compiled"]["directional"] == calls["python"]["directional"] == 3 * (2 + 1)
        assert calls["compiled"]["jac_x"] == calls["python"]["jac_x"] == 3


def test_a_failure_inside_the_compiled_jacobians_names_the_point_and_seed():
    """fmi2Error from evaluation 8 on: f at 3 points is evaluations 2-4, then each point's
    two directional derivatives 5-6, 7-8: the second seed of the second point fails, and the
    error says so, with the FMU's log."""
    with FmuModel(faulty_fmu(CACHE), start_values={"fault": 5, "fault_at": 8}) as model:
        system = FmuSystem(model, ["k"])
        with pytest.raises(FmiCallError) as info:
            system.linearise_many(np.array([[1.0, 0.0], [0.5, 0.1], [0.2, 0.3]]), np.array([4.0]))
        assert info.value.function == "fmi2GetDirectionalDerivative"
        assert info.value.log == ["[logStatusError] injected failure at evaluation 8"]
        assert "point 2 of 3, seed 2 of 2 in one compiled loop" in str(info.value)
        assert model.counters.directional == 4
