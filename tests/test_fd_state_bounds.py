"""Every evaluation stays within the states' declared ranges: on BoundedGrowth
(tests/fixtures/bounded_growth) the equilibrium x = a / b, y = w = 0 has y on its min and w
on its max, and the FMU refuses states beyond them, as vendor FMUs refuse a concentration
below 0. A central difference steps y below 0 and a forward one w above 0, as do the
warm-start noise probes, a time-domain run's perturbation, a Newton step from outside and an
integrator's error near the bound; each must stay in range, and the results match the closed
form: Jacobian [[-b, 0, 0], [0, a / b - d, 0], [0, 0, a / b - d]] (eigenvalues -b and
a / b - d), the decay exp((a / b - d) t)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.fmi.isolation import open_system
from harness.fmi.system import JacobianOptions

A, B, D = 0.5, 1.0, 1.0


def closed_form(a: float) -> np.ndarray:
    return np.diag([-B, a / B - D, a / B - D])


@pytest.mark.parametrize("method", ["forward", "central"])
def test_jacobian_at_the_bounds(bounded_growth_fd_fmu: Path, method: str) -> None:
    """The model is linear in each state, so a one-sided difference is exact up to round-off
    (eps / sqrt(eps) ~ 1e-8 of the entries): 1e-6 absolute on entries of order 1."""
    with open_system(bounded_growth_fd_fmu, ["a"], {"b": B, "d": D}, isolate=False,
                     jacobian=JacobianOptions(method=method)) as system:
        x_eq = np.array([A / B, 0.0, 0.0])
        assert np.abs(system.f(x_eq, np.array([A]))).max() == 0.0
        J = system.jac_x(x_eq, np.array([A]))
    assert J == pytest.approx(closed_form(A), abs=1e-6)


def test_the_fixture_refuses_states_out_of_range(bounded_growth_fd_fmu: Path) -> None:
    """What the steps above avoid: the FMU fails at a state beyond its range."""
    from harness.errors import FmiCallError

    with open_system(bounded_growth_fd_fmu, ["a"], {"b": B, "d": D}, isolate=False) as system:
        with pytest.raises(FmiCallError, match="outside its range"):
            system.f(np.array([A / B, -1e-9, 0.0]), np.array([A]))


def test_branch_on_the_bounds(bounded_growth_fd_fmu: Path, tmp_path: Path) -> None:
    """`fmubif continue` in a from 0.2 to 0.8 (isolated, as any vendor FMU): the equilibrium
    stays on both bounds, stable, with the closed-form eigenvalues at every point (1e-6, the
    forward differences' round-off)."""
    assert main(["--quiet", "--figures", "none", "continue", str(bounded_growth_fd_fmu),
                 "--param", "a", "--start", "0.2", "--stop", "0.8", "--set", f"b={B}",
                 "--set", f"d={D}", "--set", "x=0.2", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "branch.json").read_text())
    assert doc["points"][-1]["p"] == pytest.approx(0.8)
    for pt in doc["points"]:
        assert pt["x"][1:] == [0.0, 0.0] and pt["stable"]
        eigenvalues = sorted(complex(*e).real for e in pt["eigenvalues"])
        assert eigenvalues == pytest.approx(sorted(np.diag(closed_form(pt["p"]))), abs=1e-6)
    assert not [sp for sp in doc["special"] if sp["label"] in ("HB", "LP", "BP")]


@pytest.mark.parametrize("isolate", [True, False], ids=["model exchange", "co-simulation"])
def test_time_domain_run_from_the_bounds(bounded_growth_fd_fmu: Path, isolate: bool) -> None:
    """The verify run's perturbation moves w down from its max instead of up (and y up from
    its min): the run is in range and its rate is the closed form's slowest, a / b - d =
    -0.5 1/s. ln y(t) = const + (a / b - d) t + (dx / b)(1 - exp(-b t)) with dx = 1e-4 of
    the nominal, so the fitted rate is -0.5 to 1e-3; asserted to 0.01 (rate_tol's scale)."""
    from harness.verify import RunSpec, VerifyOptions, verify_task

    spec = RunSpec(bounded_growth_fd_fmu, {"a": A}, {"b": B, "d": D, "x": 0.2},
                   VerifyOptions(output="y", t_end=10.0), isolate=isolate)
    run = verify_task(spec)
    assert "error" not in run, run.get("error")
    assert run["interface"] == ("ModelExchange" if isolate else "CoSimulation")
    assert run["verdict"] == "s"
    assert run["growth_rate"] == pytest.approx(A / B - D, abs=0.01)


def test_newton_from_outside_stays_in_range(bounded_growth_fd_fmu: Path) -> None:
    """From x = 0.8, y = 0.2, w = -0.2 the full Newton step lands at y = -0.3, w = +0.3
    (x - a / b = 0.3 > 0 turns the population's step past 0), which the FMU refuses; clipped
    to the declared range it is the equilibrium (0.5, 0, 0) itself (x exact in one step, the
    model linear in it)."""
    from harness.settle import SettleOptions, settle

    start = {"x": 0.8, "y": 0.2, "w": -0.2}
    with open_system(bounded_growth_fd_fmu, ["a"], {"b": B, "d": D, **start},
                     isolate=False) as system:
        eq = settle(system, [A], SettleOptions())
    assert eq.message.startswith("Newton from the start values: converged")
    assert eq.x == pytest.approx([A / B, 0.0, 0.0], abs=1e-12)


def test_simulation_decaying_onto_the_bounds(bounded_growth_fd_fmu: Path) -> None:
    """y and w decay as exp((a / b - d) t) onto their bounds; over 200 s (100 e-folds) the BDF
    integrator's error steps them past 0 (by ~1e-11, its absolute tolerance), which the FMU
    refused, ending the run. The right-hand side is taken at the state clipped to the range:
    the run reaches its end, within 1e-10 of the bounds, and follows the closed form
    1e-3 exp(-0.5 t) to 1e-5 relative plus 1e-9 absolute, the integrator's global error at
    rtol 1e-8 and atol 1e-10 (measured 1e-6 and 2.2e-10)."""
    from harness.timedomain import IntegratorOptions, simulate

    with open_system(bounded_growth_fd_fmu, ["a"], {"b": B, "d": D}, isolate=False) as system:
        run = simulate(system, np.array([A / B, 1e-3, -1e-3]), np.array([A]), 200.0,
                       options=IntegratorOptions(rtol=1e-8, atol=1e-10))
    assert run.success and run.t[-1] == pytest.approx(200.0)
    assert np.abs(run.x[1:, -1]).max() < 1e-10
    exact = 1e-3 * np.exp((A / B - D) * run.t)
    assert run.x[1] == pytest.approx(exact, rel=1e-5, abs=1e-9)
    assert run.x[2] == pytest.approx(-exact, rel=1e-5, abs=1e-9)
