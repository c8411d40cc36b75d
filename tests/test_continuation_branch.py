"""Ends of a branch (UZ, MX, failed start), the branch.json document, table and plot."""
import json

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from continuation import (Branch, ContinuationOptions, FunctionSystem, Steps, System,  # noqa: E402
                          continue_equilibrium, format_special_table, plot_branch)

P_FAIL = 0.8


def fold_system(fail: str | None = None) -> FunctionSystem:
    """x' = p - x^2, whose model 'fails' beyond p = P_FAIL when asked to."""
    def f(x, p):
        if fail and p[0] > P_FAIL:
            if fail == "raise":
                raise ValueError("outside the model's domain")
            return np.array([np.nan])
        return np.array([p[0] - x[0] ** 2])
    return FunctionSystem(f, 1, ["p", "q"], ["x"])


def brusselator_branch() -> Branch:
    def f(x, p):
        A, B = p
        return np.array([A - (B + 1) * x[0] + x[0] ** 2 * x[1], B * x[0] - x[0] ** 2 * x[1]])
    system = FunctionSystem(f, 2, ["A", "B"], ["X", "Y"])
    opts = ContinuationOptions(parameter="B", p_min=1.0, p_max=8.0, steps=Steps(ds=0.05))
    return continue_equilibrium(system, [2.0, 0.5], [2.0, 1.0], opts)


def test_function_system_is_a_system():
    assert isinstance(fold_system(), System)
    assert not hasattr(fold_system(), "jac_x")


@pytest.mark.parametrize("fail, text", [("raise", "outside the model's domain"),
                                        ("nan", "non-finite")])
def test_corrector_failure_ends_with_mx_and_keeps_points(fail, text):
    opts = ContinuationOptions(parameter="p", p_min=0.0, p_max=2.0, steps=Steps(ds=0.05, ds_min=1e-6))
    reference = continue_equilibrium(fold_system(), [0.5], [0.25, 0.0], opts)
    branch = continue_equilibrium(fold_system(fail), [0.5], [0.25, 0.0], opts)
    assert not branch.success
    assert "minimum step" in branch.message and text in branch.message
    labels = [pt.label for pt in branch.points]
    assert labels[0] == "EP" and labels[-1] == "MX"
    assert labels[1:-1] == [None] * (len(labels) - 2)
    # every point was kept: the branch is the reference branch up to the failure
    p = branch.p
    assert np.all(p < P_FAIL) and P_FAIL - p[-1] < 1e-4
    n_same = np.searchsorted(reference.p, 0.5 * P_FAIL)
    np.testing.assert_allclose(p[:n_same], reference.p[:n_same], rtol=1e-12)
    np.testing.assert_allclose(branch.x[:, 0], np.sqrt(p), rtol=1e-9)
    assert branch.diagnostics["rejected_steps"] > 0


def test_point_budget_ends_with_uz():
    opts = ContinuationOptions(parameter="p", p_min=0.0, p_max=2.0, steps=Steps(ds=0.01, max_points=5))
    seen = []
    branch = continue_equilibrium(fold_system(), [0.5], [0.25, 3.0], opts,
                                  progress=lambda i, p: seen.append((i, p)))
    assert branch.success and "budget" in branch.message
    assert [pt.label for pt in branch.points] == ["EP", None, None, None, "UZ"]
    assert seen == [(i, pt.p) for i, pt in enumerate(branch.points)]
    assert branch.fixed == {"q": 3.0}


def test_failed_start_is_reported():
    system = FunctionSystem(lambda x, p: np.array([1.0 + x[0] ** 2]), 1, ["p"])
    branch = continue_equilibrium(system, [0.0], [0.0], ContinuationOptions())
    assert not branch.success and branch.message.startswith("no start point")
    assert branch.points == []


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="unknown parameter"):
        continue_equilibrium(fold_system(), [0.5], [0.25, 0.0], ContinuationOptions(parameter="V"))
    with pytest.raises(ValueError, match="outside"):
        continue_equilibrium(fold_system(), [0.5], [0.25, 0.0], ContinuationOptions(p_min=1.0))
    with pytest.raises(ValueError):
        ContinuationOptions(steps=Steps(ds=1.0, ds_max=0.5))


def test_branch_json_round_trip():
    branch = brusselator_branch()
    fmu = {"path": "b.fmu", "guid": "{0}", "model_name": "Brusselator"}
    doc = json.loads(json.dumps(branch.to_dict(fmu)))  # the document is plain JSON
    assert set(doc) == {"schema", "fmu", "parameter", "fixed", "state_names", "points",
                        "special", "diagnostics"}
    assert doc["schema"] == "fmubif.branch/1" and doc["fmu"] == fmu
    assert doc["parameter"] == "B" and doc["fixed"] == {"A": 2.0}
    assert set(doc["points"][0]) == {"p", "x", "eigenvalues", "stable", "stability", "label"}
    assert set(doc["special"][0]) == {"label", "p", "x", "omega", "first_lyapunov",
                                      "first_lyapunov_error", "criticality"}
    assert doc["special"][0]["criticality"] == "supercritical"
    assert len(doc["points"][0]["eigenvalues"][0]) == 2
    back = Branch.from_dict(doc)
    assert back.parameter == "B" and back.fixed == {"A": 2.0} and back.success
    assert [pt.label for pt in back.points] == [pt.label for pt in branch.points]
    np.testing.assert_array_equal(back.p, branch.p)
    np.testing.assert_array_equal(back.x, branch.x)
    for a, b in zip(back.points, branch.points):
        np.testing.assert_array_equal(a.eigenvalues, b.eigenvalues)
        assert a.stable == b.stable and a.stability == b.stability
    (hb,) = back.special_of("HB")
    assert hb.index == branch.special[0].index and hb.omega == branch.special[0].omega
    assert back.diagnostics["nfev"] == branch.diagnostics["nfev"]
    with pytest.raises(ValueError, match="fmubif.branch/1"):
        Branch.from_dict({**doc, "schema": "fmubif.sweep/1"})
    with pytest.raises(ValueError, match="unknown point labels"):
        Branch.from_dict({**doc, "points": [{**doc["points"][0], "label": "XX"}]})


def test_special_table():
    table = format_special_table(brusselator_branch())
    lines = table.splitlines()
    assert lines[0].split()[:2] == ["label", "B"]
    assert lines[2].split()[:3] == ["HB", "5", "2"]
    assert lines[2].split()[-1] == "supercritical"


def test_plot_styles_and_labels():
    branch = brusselator_branch()
    ax = plot_branch(branch, y="X")
    styles = {line.get_linestyle() for line in ax.get_lines() if len(line.get_xdata()) > 1}
    assert styles == {"-", "--"}
    assert {t.get_text() for t in ax.texts} == {"EP", "HB", "UZ"}
    assert ax.get_xlabel() == "B" and ax.get_ylabel() == "X"
    ax2 = plot_branch(branch)  # the norm, on a fresh figure
    np.testing.assert_allclose(ax2.get_lines()[0].get_ydata(),
                               np.linalg.norm(branch.x, axis=1)[:len(ax2.get_lines()[0].get_ydata())])
    with pytest.raises(ValueError, match="unknown state"):
        plot_branch(branch, y="Z")


def test_missed_special_point_is_reported():
    """With Hopf detection off, the Brusselator's pair still crosses the axis: the
    branch says the eigenvalue count changed without a located special point."""
    def f(x, p):
        A, B = p
        return np.array([A - (B + 1) * x[0] + x[0] ** 2 * x[1], B * x[0] - x[0] ** 2 * x[1]])
    opts = ContinuationOptions(parameter="B", p_min=1.0, p_max=8.0, steps=Steps(ds=0.05),
                               detect_hopf=False)
    branch = continue_equilibrium(FunctionSystem(f, 2, ["A", "B"]), [2.0, 0.5], [2.0, 1.0], opts)
    assert not branch.special
    (warning,) = branch.diagnostics["warnings"]
    assert "changed by 2" in warning and "none" in warning
    assert not brusselator_branch().diagnostics["warnings"]
