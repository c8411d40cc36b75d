"""The study's runs beside its Hopf curves and its second model (issue 19), on TrailingWheel,
whose Hopf curves in (V, c) have a closed form (docs/trailing_wheel.md): the Routh-Hurwitz
quadratic in V, two roots V1(c) < V2(c) that meet at the nose c_max, the largest damping at
which it shimmies. The second model is the same FMU with a softer king pin (k = 1800 N m/rad
instead of 2000), whose nose lies 0.37 higher in c: its curve is known in closed form too."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from harness.cli import main
from harness.fmi.embedded import embedded_fmu
from harness.plots import figures
from harness.study import PLANS
from harness.study_file import read_config, write_config

SECOND_K = 1800.0
# the nose inside the box (c_max = 11.61 and 11.98), so both curves turn within it
STUDY = ["--across", "c=6:13:3", "--grid", "V=3:63:2", "--grid", "c=6:12:1", "--cycles", "none",
         "--second-model", "TrailingWheel", "--second-set", f"k={SECOND_K:g}"]


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("study")
    assert main(["--quiet", "study", "--model", "TrailingWheel", "--out", str(out), "--jobs", "2",
                 *STUDY]) == 0
    return out


def _read(path: Path) -> dict:
    return json.loads(path.read_text())


def _roots(trailing_wheel, c: float, **changes) -> np.ndarray:
    """The closed form's critical speeds at damping c, ascending (none beyond the nose)."""
    q = trailing_wheel.params(c=c, **changes)
    Iz, s, k, e, Cfa = (q[n] for n in ("Iz", "sigma", "k", "e", "Cfa"))
    roots = np.roots([c * Iz, c ** 2 * s - Iz * Cfa * e * (s - e), c * s * (Cfa * e ** 2 + k * s)])
    return np.sort(roots.real) if np.all(np.isreal(roots)) else np.empty(0)


def _nose(trailing_wheel, **changes) -> tuple[float, float]:
    """(V, c) where the two critical speeds meet: the discriminant of the quadratic is zero."""
    def gap(c: float) -> float:
        q = trailing_wheel.params(c=c, **changes)
        Iz, s, k, e, Cfa = (q[n] for n in ("Iz", "sigma", "k", "e", "Cfa"))
        b = c ** 2 * s - Iz * Cfa * e * (s - e)
        return b * b - 4 * c * Iz * c * s * (Cfa * e ** 2 + k * s)

    c = brentq(gap, 8.0, 20.0, xtol=1e-14)
    q = trailing_wheel.params(c=c, **changes)
    b = c ** 2 * q["sigma"] - q["Iz"] * q["Cfa"] * q["e"] * (q["sigma"] - q["e"])
    return -b / (2 * c * q["Iz"]), c


def test_boundary_runs_sit_either_side_of_the_closed_form_curve(study: Path, trailing_wheel) -> None:
    """At 3 levels of c, both crossings of the curve get a run 2 % below and above: each
    crossing is the closed form's V1 or V2 to 1e-5 relative (cubic interpolation between curve
    points <= 0.05 of the ranges apart; measured <= 1.1e-6), so each run sits 2 % from it to
    that accuracy; the expected verdict is the closed form's side, and every run agrees."""
    doc = _read(study / "boundary_runs.json")
    assert doc["schema"] == "fmubif.boundary_runs/1" and len(doc["levels"]) == 3
    runs = doc["runs"]
    assert len(runs) == 12 and not doc["failed"] and not doc["skipped"]
    for run in runs:
        roots = _roots(trailing_wheel, run["c"])
        exact = roots[np.argmin(abs(roots - run["crossing"]))]
        np.testing.assert_allclose(run["crossing"], exact, rtol=1e-5)
        np.testing.assert_allclose(run["V"], exact * (1 + run["offset"]), rtol=1e-5)
        assert abs(run["offset"]) == 0.02
        rate = max(trailing_wheel.eigenvalues(V=run["V"], c=run["c"]).real)
        assert run["expected"] == ("u" if rate > 0 else "s"), (run, rate)
        assert run["verdict"] == run["expected"] and run["agrees"]
    report = (study / "report.md").read_text()
    assert "**12 of 12 boundary runs agree with the curves.**" in report
    assert "| c | V | side of the curve | expected | verdict | growth rate (1/s) | agrees |" in report
    assert len(list((study / "boundary" / "runs").glob("*.json"))) == 12


def test_second_model_boundary_against_the_closed_form(study: Path, trailing_wheel) -> None:
    """The reported largest difference in V along the curve is the closed form's: at every
    point of the first model's curve (exact to its corrector, ~1e-10) below the second's nose,
    the nearest closed-form critical speed of k = 1800 — to 1e-4 relative, the accuracy of
    interpolating the second curve between its points (measured: 2e-7). The noses (TP) are
    the closed form's to 1e-6 relative (located by the curve's turning-point test)."""
    doc = _read(study / "boundary_compare.json")
    assert doc["schema"] == "fmubif.boundary_compare/1"
    assert doc["labels"] == ["TrailingWheel", f"TrailingWheel (k = {SECOND_K:g})"]
    (pair,) = doc["curves"]
    assert (pair["first"], pair["second"]) == (1, 1)
    points = _read(study / "hopf_curve_1.json")["points"]
    gaps = []
    for pt in points:
        v, c = pt["params"]["V"], pt["params"]["c"]
        roots = _roots(trailing_wheel, c, k=SECOND_K)
        if len(roots):
            gaps.append(abs(v - roots[np.argmin(abs(roots - v))]))
    assert pair["compared"] == len(gaps) == len(points)  # the second's nose lies beyond
    np.testing.assert_allclose(pair["largest"], max(gaps), rtol=1e-4)
    np.testing.assert_allclose(doc["largest"], max(gaps), rtol=1e-4)
    (nose,) = doc["noses"]
    first, second = _nose(trailing_wheel), _nose(trailing_wheel, k=SECOND_K)
    np.testing.assert_allclose(nose["first_at"], first, rtol=1e-6)
    np.testing.assert_allclose(nose["second_at"], second, rtol=1e-6)
    np.testing.assert_allclose(nose["difference"], np.subtract(second, first), rtol=1e-4)
    report = (study / "report.md").read_text()
    assert f"## Second model: TrailingWheel (k = {SECOND_K:g})" in report
    assert f"**Largest difference in V between the boundaries: {doc['largest']:.4g}.**" in report
    assert len(list((study / "second" / "branches").glob("*.json"))) == 3


def test_figures_mark_the_runs_and_set_the_boundaries_side_by_side(study: Path) -> None:
    """boundary.png draws the 12 runs beside the curves; boundary_compare.png both models'
    curves with units on the axes; `fmubif plot` redraws both from the files."""
    assert (study / "boundary_compare.png").stat().st_size > 10_000
    drawn = figures(study)
    ax = drawn["boundary"].axes[0]
    labels = ax.get_legend_handles_labels()[1]
    assert {"runs 2% beside the curves: s", "runs 2% beside the curves: u"} <= set(labels)
    assert "disagrees with the curves" not in labels
    compare = drawn["boundary_compare"].axes[0]
    assert compare.get_xlabel() == "V (m/s)"
    assert compare.get_ylabel() == f"c ({_read(study / 'sweep.json')['units']['c']})"
    assert compare.get_legend_handles_labels()[1] == ["TrailingWheel", f"TrailingWheel (k = {SECOND_K:g})"]


def test_options_round_trip_through_the_command_and_the_study_file(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """--boundary-runs, --boundary-margin, --second-model and --second-set reach the plan,
    --write-config writes them, the study file reads them back; bad values are refused."""
    capsys.readouterr()
    assert main(["study", "--model", "TrailingWheel", "--boundary-runs", "0", "--boundary-margin",
                 "0.05", "--second-model", "NoseGearModes10", "--second-set", "k=1800",
                 "--write-config"]) == 0
    text = capsys.readouterr().out
    assert "boundary_runs = 0" in text and "boundary_margin = 0.05" in text
    assert 'second_model = "NoseGearModes10"' in text and "[second_values]\nk = 1800.0" in text
    config = tmp_path / "study.toml"
    config.write_text(text)
    with pytest.raises(ValueError, match="key 'across': variable 'c': no such variable in the "
                                         "model description of .*NoseGearModes10.fmu"):
        read_config(config)  # the gear has other parameters
    config.write_text(text.replace("NoseGearModes10", "TrailingWheel"))
    fmu, plan = read_config(config)
    assert (plan.boundary_runs, plan.boundary_margin) == (0, 0.05)
    assert (plan.second_model, dict(plan.second_values)) == ("TrailingWheel", {"k": 1800.0})
    assert read_config(config) == (fmu, plan)
    written = tmp_path / "again.toml"
    written.write_text(write_config(plan, fmu))
    assert read_config(written) == (fmu, plan)
    config.write_text(text.replace("boundary_margin = 0.05", "boundary_margin = 0.7"))
    with pytest.raises(ValueError, match=r"study.toml: boundary_margin must be a fraction"):
        read_config(config)
    default = write_config(PLANS["TrailingWheel"], embedded_fmu("TrailingWheel"))
    assert '# second_model = "..."' in default and "boundary_runs = 3" in default
    with pytest.raises(SystemExit) as info:  # a usage error
        main(["--quiet", "study", "--second-set", "k=1", "--out", str(tmp_path / "x")])
    assert info.value.code == 2


def test_resumed_study_reruns_only_the_missing_boundary_runs(study: Path, tmp_path: Path) -> None:
    """Two runs beside the curves removed (as if the study had stopped before them): --resume
    computes those two, reads the other ten back, and boundary_runs.json is the same."""
    folder = tmp_path / "copy"
    shutil.copytree(study, folder)
    files = sorted((folder / "boundary" / "runs").glob("*.json"))
    kept = {p: p.stat().st_mtime_ns for p in files[2:]}
    for path in files[:2]:
        path.unlink()
    assert main(["--quiet", "study", "--model", "TrailingWheel", "--out", str(folder), "--jobs", "1",
                 *STUDY, "--resume"]) == 0
    assert {p: p.stat().st_mtime_ns for p in kept} == kept and all(p.exists() for p in files[:2])
    assert "| runs beside the curves (12) |" in (folder / "report.md").read_text()
    row = next(l for l in (folder / "report.md").read_text().splitlines()
               if l.startswith("| runs beside the curves"))
    assert row.split("|")[4:6] == [" 2 ", " 10 "]  # computed, resumed
    old, new = _read(study / "boundary_runs.json"), _read(folder / "boundary_runs.json")
    assert [(r["V"], r["c"], r["verdict"]) for r in new["runs"]] == \
        [(r["V"], r["c"], r["verdict"]) for r in old["runs"]]
