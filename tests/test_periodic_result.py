"""CycleBranch as data: the fmubif.cycles/1 document, the plot, the progress hook, options
and failures reported in the result."""
import json
from dataclasses import replace

import numpy as np
import pytest

from continuation import (CYCLE_STEPS, CycleBranch, CycleOptions, continue_cycles,
                          plot_cycle_amplitude)
from continuation.system import FunctionSystem


def bautin() -> FunctionSystem:
    def f(x, p):
        r2 = x[0] ** 2 + x[1] ** 2
        g = p[0] + p[1] * r2 - r2 ** 2
        return np.array([g * x[0] - x[1], x[0] + g * x[1]])
    return FunctionSystem(f, 2, ["beta1", "beta2"], ["x", "y"])


@pytest.fixture(scope="module")
def progress_and_branch():
    calls = []
    opts = CycleOptions(parameter="beta1", p_min=-1.0, p_max=0.1,
                        steps=replace(CYCLE_STEPS, ds=0.05, ds_max=0.1), ntst=10, ncol=4)
    branch = continue_cycles(bautin(), np.zeros(2), np.array([0.0, 1.0]), 1.0, opts,
                             progress=lambda i, p: calls.append((i, p)))
    assert branch.success, branch.message
    return calls, branch


def test_progress_is_called_once_per_point(progress_and_branch):
    calls, branch = progress_and_branch
    assert [i for i, _ in calls] == list(range(len(branch.points)))
    assert [p for _, p in calls] == [pt.p for pt in branch.points]


def test_document_round_trip(progress_and_branch):
    _, branch = progress_and_branch
    doc = json.loads(json.dumps(branch.to_dict()))
    assert doc["schema"] == "fmubif.cycles/1"
    assert doc["parameter"] == "beta1" and doc["fixed"] == {"beta2": 1.0}
    assert doc["state_names"] == ["x", "y"]
    first = doc["points"][1]
    assert set(first) == {"p", "period", "amplitude", "max", "min", "multipliers", "resolved",
                          "stable", "label"}
    assert len(first["multipliers"]) == 2 and len(first["multipliers"][0]) == 2
    assert first["resolved"] == [True, True]  # nothing stiff here
    for name in ("x", "y"):  # by state: the half swing between the extremes
        assert first["amplitude"][name] == pytest.approx(
            0.5 * (first["max"][name] - first["min"][name]), rel=1e-12)
    assert "checkpoint" not in doc  # the family ended on its bound
    assert [s["label"] for s in doc["special"]] == ["HB", "LPC"]
    assert doc["diagnostics"]["success"] is True
    back = CycleBranch.from_dict(doc)
    assert np.array_equal(back.p, branch.p)
    assert np.array_equal(back.amplitude, branch.amplitude)
    assert np.array_equal(back.stable, branch.stable)
    assert all(np.array_equal(a.multipliers, b.multipliers)
               for a, b in zip(back.points, branch.points))
    lpc, = back.special_of("LPC")
    assert lpc.index == branch.special_of("LPC")[0].index
    assert lpc.multiplier == branch.special_of("LPC")[0].multiplier
    assert back.diagnostics["ntst"] == 10 and back.success


def test_profiles_on_request(progress_and_branch):
    _, branch = progress_and_branch
    doc = json.loads(json.dumps(branch.to_dict(profiles=True)))
    prof = doc["points"][3]["profile"]
    assert len(prof["s"]) == len(prof["x"]) == 10 * 4 + 1
    assert prof["s"][0] == 0.0 and prof["s"][-1] == 1.0
    back = CycleBranch.from_dict(doc)
    assert np.array_equal(back.points[3].profile, branch.points[3].profile)
    # the stored orbit is the circle of the reported amplitude (to the collocation error
    # at the interior nodes on 10 intervals, ~2e-7 relative; O(h^(2 ncol)) at mesh points)
    r = np.hypot(*back.points[3].profile.T)
    assert np.allclose(r, back.points[3].amplitude[0], rtol=1e-6)


def test_wrong_schema_is_refused():
    with pytest.raises(ValueError, match="fmubif.cycles/1"):
        CycleBranch.from_dict({"schema": "fmubif.branch/1"})


def test_plot_styles_and_labels(progress_and_branch):
    _, branch = progress_and_branch
    ax = plot_cycle_amplitude(branch, "x")
    styles = {line.get_linestyle() for line in ax.get_lines() if len(line.get_xdata()) > 1}
    assert styles == {"-", "--"}  # unstable inner cycles, stable outer ones
    assert {t.get_text() for t in ax.texts} >= {"HB", "LPC", "UZ"}
    assert ax.get_xlabel() == "beta1"
    with pytest.raises(ValueError, match="unknown state"):
        plot_cycle_amplitude(branch, "z")


def test_options_are_checked():
    with pytest.raises(ValueError):
        CycleOptions(p_min=1.0, p_max=0.0)
    with pytest.raises(ValueError):
        CycleOptions(steps=replace(CYCLE_STEPS, ds=1.0, ds_max=0.5))
    with pytest.raises(ValueError):
        CycleOptions(adapt_every=-1)
    with pytest.raises(ValueError, match="unknown parameter"):
        continue_cycles(bautin(), np.zeros(2), np.array([0.0, 1.0]), 1.0,
                        CycleOptions(parameter="nope"))


def test_a_failing_model_ends_the_result_not_the_program():
    def f(x, p):
        raise RuntimeError("solver diverged")
    system = FunctionSystem(f, 2, ["k"], jac_x=lambda x, p: np.array([[0.0, -1.0], [1.0, 0.0]]))
    branch = continue_cycles(system, np.zeros(2), np.array([0.0]), 1.0, CycleOptions())
    assert not branch.success
    assert "no start orbit" in branch.message and "solver diverged" in branch.message
    assert branch.points[0].label == "HB"
