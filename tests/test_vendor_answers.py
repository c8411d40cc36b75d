"""Right answers on any vendor FMU: neutral stability, honest criticality, settling from the
unstable side, degenerate input (issue 15, classes 1, 2, 3 and 5).

Each class is tried on a fixture FMU built by the test suite whose answer has a closed form
(tests/fixtures: Oscillator, SpringChain, Stateless), with and without directional
derivatives, since the finite-difference Jacobians of vendor FMUs are where noise enters.
  Oscillator   x' = v, v' = (-k (x - x0) - c v - c3 v^3) / m: equilibrium (x0, 0); eigenvalues
               (-c +- sqrt(c^2 - 4 k m)) / (2 m); an HB at c = 0 with omega = sqrt(k / m) and
               l1 = -3 c3 omega / (2 m (1 + omega^2)) for |q| = 1 (derived in the test of l1);
               l1 = 0 exactly when c3 = 0 (a linear system).
  SpringChain  two undamped masses: every eigenvalue on the imaginary axis, for all k2 > 0.
  Stateless    no continuous states.
"""
import json
import time

import numpy as np
import pytest

import harness.cli.branch_commands as analysis_cli
from harness.cli import main
from harness.errors import SettleError
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem
from harness.settle import SettleOptions, settle


def _continue(fmu, out, *extra: str) -> int:
    return main(["-q", "continue", str(fmu), "--out", str(out), *extra])


def _branch(out) -> dict:
    return json.loads((out / "branch.json").read_text())


# ---- 1. neutral branches ------------------------------------------------------------------

@pytest.mark.parametrize("variant", ["spring_chain_fd_fmu", "spring_chain_fmu"])
def test_an_undamped_chain_is_neutral_with_no_hopf_point(variant, request, tmp_path, capsys):
    """Eigenvalues +-i omega_1,2 exactly, all along k2 = 0.5..5: no HB, every point neutral
    (before: 24 HBs on the finite-difference variant, stability flipping on Re ~ 1e-16)."""
    fmu = request.getfixturevalue(variant)
    assert main(["continue", str(fmu), "--param", "k2", "--start", "0.5", "--stop", "5",
                 "--out", str(tmp_path)]) == 0
    doc = _branch(tmp_path)
    assert [sp["label"] for sp in doc["special"] if sp["label"] == "HB"] == []
    assert {pt["stability"] for pt in doc["points"]} == {"neutral"}
    assert not any(pt["stable"] for pt in doc["points"])
    assert doc["diagnostics"]["stability"]["neutral"] == len(doc["points"])
    assert any("neutral" in w for w in doc["diagnostics"]["warnings"])
    assert "neutral:" in capsys.readouterr().out  # the printed summary says so


def test_the_openmodelica_mass_spring_chain_is_neutral(vendor_fmus, tmp_path):
    """The vendor FMU the issue measured on (OpenModelica, finite differences, isolated):
    undamped, so neutral all along k2 with no HB; the damped Mass_Damper stays stable."""
    assert _continue(vendor_fmus["MassSpringSystem"], tmp_path / "chain", "--param", "k2",
                     "--start", "0.5", "--stop", "5") == 0
    doc = _branch(tmp_path / "chain")
    assert doc["special"] == [] or all(sp["label"] != "HB" for sp in doc["special"])
    assert {pt["stability"] for pt in doc["points"]} == {"neutral"}
    assert _continue(vendor_fmus["Mass_Damper"], tmp_path / "damped", "--param", "f",
                     "--start", "0", "--stop", "1000") == 0
    assert {pt["stability"] for pt in _branch(tmp_path / "damped")["points"]} == {"stable"}


def test_a_genuine_hopf_point_is_still_located_exactly(oscillator_fd_fmu, tmp_path):
    """The damping c crossing 0 at k = 2, m = 0.5 (omega = 2): located to 1e-8 of the range
    (brentq on Re lambda, which the tolerance band does not move); stable before, unstable
    after, beyond their bands."""
    assert _continue(oscillator_fd_fmu, tmp_path, "--param", "c", "--start", "0.7", "--stop",
                     "-0.9", "--set", "k=2", "--set", "m=0.5") == 0
    doc = _branch(tmp_path)
    hb = [sp for sp in doc["special"] if sp["label"] == "HB"]
    assert len(hb) == 1
    assert abs(hb[0]["p"]) < 1e-8 * 1.6 and hb[0]["omega"] == pytest.approx(2.0, rel=1e-8)
    # a step lands on the HB itself (c = -1.4e-16): that point is neutral, confirmed when
    # the pair leaves its band on the unstable side
    regular = [pt for pt in doc["points"] if pt["label"] != "HB"]
    expected = ["stable" if pt["p"] > 1e-8 else "unstable" if pt["p"] < -1e-8 else "neutral"
                for pt in regular]
    assert [pt["stability"] for pt in regular] == expected and "neutral" in expected


# ---- 2. criticality read from noise ---------------------------------------------------------

def test_a_linear_hopf_point_is_degenerate(oscillator_fd_fmu, tmp_path):
    """c3 = 0: l1 = 0 exactly. With finite-difference Jacobians it used to come out as
    -8e-10 and 'supercritical'; now its error estimate covers it."""
    assert _continue(oscillator_fd_fmu, tmp_path, "--param", "c", "--start", "0.5", "--stop",
                     "-0.5") == 0
    (hb,) = [sp for sp in _branch(tmp_path)["special"] if sp["label"] == "HB"]
    assert hb["criticality"] == "degenerate"
    assert hb["first_lyapunov_error"] > 0 and abs(hb["first_lyapunov"]) <= 3 * hb["first_lyapunov_error"]


def test_a_sweep_of_linear_hopf_points_is_degenerate_throughout(oscillator_fd_fmu, tmp_path):
    """Over the mass (before: super/sub/sub/super from noise)."""
    assert main(["-q", "sweep", str(oscillator_fd_fmu), "--param", "c", "--start", "0.5",
                 "--stop", "-0.5", "--across", "m=0.5:2:4", "--out", str(tmp_path)]) == 0
    sweep = json.loads((tmp_path / "sweep.json").read_text())
    assert [p["criticality"] for p in sweep["boundary"]] == ["degenerate"] * 4


@pytest.mark.parametrize("variant", ["oscillator_fd_fmu", "oscillator_fmu"])
def test_cubic_damping_is_supercritical_with_its_closed_form(variant, request, tmp_path):
    """c3 = 1, k = m = 1: l1 = -3 c3 omega / (2 m (1 + omega^2)) = -0.75. From A = [[0, 1],
    [-w^2, 0]], q = (1, i w) / s, s = sqrt(1 + w^2), p = (w, i) s / (2 w) ... with <p, q> = 1,
    and C(q, q, qb) = (0, -6 c3 |q2|^2 q2 / m): l1 = Re <p, C> / (2 w). Tolerance 1e-6: the
    Jacobian's forward differences (1.5e-8) and the quotients' O(h^4) error are far below."""
    fmu = request.getfixturevalue(variant)
    assert _continue(fmu, tmp_path, "--param", "c", "--start", "0.5", "--stop", "-0.5",
                     "--set", "c3=1") == 0
    (hb,) = [sp for sp in _branch(tmp_path)["special"] if sp["label"] == "HB"]
    assert hb["first_lyapunov"] == pytest.approx(-0.75, rel=1e-6)
    assert hb["criticality"] == "supercritical" and hb["first_lyapunov_error"] < 1e-6


# ---- 3. settling from the unstable side -----------------------------------------------------

def test_continue_starts_on_the_unstable_side_by_newton(oscillator_fmu, tmp_path):
    """c = -0.5: the equilibrium (x0, 0) = (1, 0) is unstable (growth 0.25 1/s), the start
    values (0, 0) are not on it. Newton from the start values finds it at once (before: a
    100 s simulation of a growing oscillation, then failure or a long Newton)."""
    assert _continue(oscillator_fmu, tmp_path, "--param", "c", "--start", "-0.5", "--stop",
                     "0.5") == 0
    doc = _branch(tmp_path)
    np.testing.assert_allclose(doc["points"][0]["x"], [1.0, 0.0], atol=1e-12)
    assert doc["points"][0]["stability"] == "unstable"
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["seconds"]["settle"] < 0.5  # a few Newton steps, no simulation


def test_a_fallback_simulation_stops_when_the_response_grows(oscillator_fmu):
    """Newton refused (no iterations allowed), so the simulation runs: the unstable
    response grows, and the run stops once its derivatives are 100 times their smallest,
    far short of t_max, with the best state seen kept for Newton."""
    with FmuModel(oscillator_fmu, start_values={"c": -0.5, "k": 1.0625}) as model:
        system = FmuSystem(model, ["c"])
        with pytest.raises(SettleError) as info:
            settle(system, [-0.5], SettleOptions(t_max=1000.0, max_newton=0))
    message, result = str(info.value), info.value.result
    assert "then the simulation stopped at t =" in message and "the response grows" in message
    assert 0 < result.t_settle < 60.0  # e^(0.25 t): residual 1 to 100 x its minimum by ~20 s


def test_a_fallback_simulation_stops_when_the_response_stalls(spring_chain_fmu):
    """Undamped: the response neither decays nor grows, the run stops after two windows of
    equal range, not at t_max."""
    with FmuModel(spring_chain_fmu) as model:
        system = FmuSystem(model, ["k2"])
        with pytest.raises(SettleError) as info:
            settle(system, [1.0], SettleOptions(t_max=1e4, max_newton=0))
    assert "the response stalls" in str(info.value) and info.value.result.t_settle < 1e4


def test_settle_options_on_continue(oscillator_fmu, tmp_path):
    """continue takes settle's options: simulate first for at most 2 s, then Newton."""
    assert _continue(oscillator_fmu, tmp_path, "--param", "c", "--start", "0.5", "--stop",
                     "0.1", "--no-newton-first", "--t-max", "2") == 0
    assert json.loads((tmp_path / "timing.json").read_text())["seconds"]["settle"] > 0
    with pytest.raises(SystemExit) as info:  # a usage error
        _continue(oscillator_fmu, tmp_path / "b", "--param", "c", "--start", "0.5", "--stop",
                  "0.1", "--t-max", "-1")
    assert info.value.code == 2


# ---- 5. degenerate input ------------------------------------------------------------------

@pytest.mark.parametrize("command", [
    ["settle", "--set", "a=2"],
    ["continue", "--param", "a", "--start", "1", "--stop", "2"],
    ["sweep", "--param", "a", "--start", "1", "--stop", "2", "--across", "a=1:2:2"],
    ["verify", "--grid", "a=1:2:2"]])
def test_an_fmu_without_states_is_a_clear_error(stateless_fmu, tmp_path, capsys, command):
    name, *rest = command
    assert main(["-q", name, str(stateless_fmu), *rest, "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "Stateless.fmu" in err and "no continuous states" in err and "Traceback" not in err
    assert [p.name for p in tmp_path.iterdir()] == []  # nothing written, nothing computed


def test_start_equal_to_stop_is_a_usage_error(oscillator_fmu, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        _continue(oscillator_fmu, tmp_path, "--param", "c", "--start", "0.5", "--stop", "0.5")
    assert info.value.code == 2
    assert "--start and --stop are both 0.5" in capsys.readouterr().err


def test_a_spent_point_budget_exits_2(oscillator_fmu, tmp_path, capsys):
    """The README: a branch that stops early keeps its points and exits with code 2."""
    assert _continue(oscillator_fmu, tmp_path, "--param", "c", "--start", "0.5", "--stop",
                     "-0.5", "--points", "3") == 2
    err = capsys.readouterr().err
    assert "stopped early" in err and "point budget of 3" in err
    assert len(_branch(tmp_path)["points"]) >= 3


def test_an_existing_out_is_refused_before_computing(oscillator_fmu, tmp_path, capsys, monkeypatch):
    (tmp_path / "branch.json").write_text("{}")

    def never(*args, **kwargs):
        raise AssertionError("computed although the result was in the way")

    monkeypatch.setattr(analysis_cli, "run_branch", never)
    clock = time.perf_counter()
    assert _continue(oscillator_fmu, tmp_path, "--param", "c", "--start", "0.5", "--stop",
                     "-0.5") == 1
    assert "a finished result is already there" in capsys.readouterr().err
    assert time.perf_counter() - clock < 5.0
