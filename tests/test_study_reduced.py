"""A reduced study end to end (3 loads, 6 time-domain runs) on TrailingWheel, whose Hopf points
and eigenvalues have a closed form (docs/trailing_wheel.md), and `fmubif plot` redrawing
its figures from the result files."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from harness.cli import main
from harness.study import MARGIN
from harness.verify import compare

FIGURES = ("branch", "sweep", "boundary", "verify")


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("study")
    code = main(["--quiet", "--figures", "png,pdf", "study", "--model", "TrailingWheel", "--out", str(out), "--jobs", "2",
                 "--across", "c=4:10:3", "--grid", "V=3:63:3", "--grid", "c=4:10:2"])
    assert code == 0
    return out


def _read(path: Path) -> dict:
    return json.loads(path.read_text())


def test_reduced_study_writes_every_result(study: Path) -> None:
    for name in ("manifest.json", "branch.json", "timing.json", "sweep.json", "sweep_timing.json",
                 "verify.json", "verify_timing.json", "report.md"):
        assert (study / name).exists(), name
    for name in FIGURES:
        assert (study / f"{name}.png").stat().st_size > 10_000 and (study / f"{name}.pdf").exists()
    assert len(list((study / "branches").glob("*.json"))) == 3
    assert len(list((study / "runs").glob("*.json"))) == 6
    verify = _read(study / "verify.json")
    assert verify["schema"] == "fmubif.verify/1" and len(verify["runs"]) == 6
    assert all(r["verdict"] in "sum" and r["seconds"] > 0 for r in verify["runs"])
    assert all(r["interface"] == "CoSimulation" for r in verify["runs"])  # the FMU has CS
    report = (study / "report.md").read_text()
    assert "6 runs were integrated by the FMU itself (Co-Simulation), 0 by fmubif" in report
    assert "| V | c | omega (rad/s) | f (Hz) | l1 | criticality |" in report
    assert "time-domain grid of 6 runs" in report


def test_boundary_at_the_closed_form_hopf_speeds(study: Path, trailing_wheel) -> None:
    """Every Hopf point of the sweep on the Routh-Hurwitz curve to 1e-8 (the localisation
    accuracy); at c = 4 the second root (96.3) lies beyond the branch's end at 80."""
    sweep = _read(study / "sweep.json")
    for c in (4.0, 7.0, 10.0):
        want = [v for v in trailing_wheel.critical_speeds(c=c, c3=1.0) if v < 80.0]
        got = sorted(b["V"] for b in sweep["boundary"] if b["c"] == c)
        np.testing.assert_allclose(got, want, rtol=1e-8)


def test_time_domain_verdicts_agree_with_the_continuation(study: Path, trailing_wheel) -> None:
    """Every run farther than 2 % from the boundary: the verdict is the continuation's
    stability and the closed form's; its fitted rate is the leading eigenvalue's real part
    (small perturbation, so the linear rate) to 8 % + 0.01 1/s: the peaks of psi also carry
    the faster decaying modes, which bias the fit (measured 0.1 % to 5.2 % on this grid)."""
    verify, sweep = _read(study / "verify.json"), _read(study / "sweep.json")
    comparisons = compare(verify, sweep)
    decisive = [c for c in comparisons if c.distance > MARGIN]
    assert len(decisive) >= 5  # the grid was chosen away from the boundary
    assert all(c.agrees for c in decisive), [c for c in decisive if not c.agrees]
    for run in verify["runs"]:
        rate = max(trailing_wheel.eigenvalues(V=run["V"], c=run["c"]).real)
        assert run["verdict"] == ("s" if rate < 0 else "u")
        assert abs(run["growth_rate"] - rate) < 0.08 * abs(rate) + 0.01, (run, rate)


def test_plot_redraws_the_same_figures_from_the_files(study: Path, tmp_path: Path) -> None:
    """Delete every figure, `fmubif plot` the copied folder: the same files, pixel for pixel
    (PNG by default; the PDFs on request)."""
    folder = tmp_path / "copy"
    shutil.copytree(study, folder)
    for figure in folder.glob("*.p[nd][gf]"):
        figure.unlink()
    assert main(["--quiet", "plot", str(folder)]) == 0
    assert not list(folder.glob("*.pdf"))
    assert main(["--quiet", "--figures", "pdf", "plot", str(folder)]) == 0
    for name in FIGURES:
        assert (folder / f"{name}.pdf").exists()
        np.testing.assert_array_equal(imread(folder / f"{name}.png"), imread(study / f"{name}.png"))


def test_resumed_study_computes_only_what_is_missing(study: Path, tmp_path: Path) -> None:
    """One branch and two runs removed (as if the study had been stopped before them):
    --resume computes exactly those three, leaves every other piece untouched, and the
    documents built from the pieces are the same as before."""
    folder = tmp_path / "copy"
    shutil.copytree(study, folder)
    removed = [folder / "branches" / "c=7.json", *sorted((folder / "runs").glob("V=33,*.json"))]
    assert len(removed) == 3
    for path in removed:
        path.unlink()
    kept = {p: p.stat().st_mtime_ns for p in [*(folder / "branches").glob("*.json"),
                                              *(folder / "runs").glob("*.json"),
                                              *folder.glob("hopf_curve*.json")]}
    args = ["--quiet", "study", "--model", "TrailingWheel", "--out", str(folder), "--jobs", "1",
            "--across", "c=4:10:3", "--grid", "V=3:63:3", "--grid", "c=4:10:2"]
    assert main(args) == 1  # no --resume: the earlier work is not started over
    assert main(args + ["--resume"]) == 0
    assert {p: p.stat().st_mtime_ns for p in kept} == kept
    assert all(p.exists() for p in removed)
    assert _read(folder / "sweep_timing.json")["computed"] == 1
    assert _read(folder / "verify_timing.json")["computed"] == 2
    assert _read(folder / "sweep.json")["boundary"] == _read(study / "sweep.json")["boundary"]
    old, new = _read(study / "verify.json")["runs"], _read(folder / "verify.json")["runs"]
    assert [(r["V"], r["c"], r["verdict"], r["growth_rate"]) for r in new] == \
        [(r["V"], r["c"], r["verdict"], r["growth_rate"]) for r in old]
    report = (folder / "report.md").read_text()
    assert "| one branch" in report
    # the curves phase had finished: its curves are read back, not computed again
    (row,) = [line for line in report.splitlines() if line.startswith("| Hopf curves (")]
    count = len(list(folder.glob("hopf_curve_*.json")))
    assert row.split("|")[4:6] == [" 0 ", f" {count} "]
    assert report.split("## Hopf curves")[1].split("##")[0] == \
        (study / "report.md").read_text().split("## Hopf curves")[1].split("##")[0]


def test_study_cycles_run_from_one_hopf_point_to_the_other(study: Path, trailing_wheel) -> None:
    """The branch's limit cycles (issue 20): the family born at the first Hopf point ends at
    the second, both located on the closed-form Routh-Hurwitz speeds to 1e-6 relative (the
    family's end is found by Brent on the equilibria's eigenvalues, to ~1e-8 of the range);
    the period at either end is 2 pi / omega of the closed-form critical pair to 1e-6; the
    second Hopf point starts no family of its own (it would retrace the same orbits)."""
    family = _read(study / "cycles" / "cycles_1.json")
    assert family["schema"] == "fmubif.cycles/1" and family["finished"]
    assert not (study / "cycles" / "cycles_2.json").exists()
    speeds = [v for v in trailing_wheel.critical_speeds(c3=1.0) if v < 80.0]
    ends = [sp for sp in family["special"] if sp["label"] == "HB"]
    np.testing.assert_allclose([sp["p"] for sp in ends], speeds, rtol=1e-6)
    for sp in ends:
        omega = max(trailing_wheel.eigenvalues(V=sp["p"]).imag)
        np.testing.assert_allclose(sp["period"], 2 * np.pi / omega, rtol=1e-6)
    assert max(pt["amplitude"]["psi"] for pt in family["points"]) > 0.01  # a real orbit


def test_report_tabulates_the_cycles_in_degrees(study: Path) -> None:
    """report.md's table of the family: each row's amplitude is the family's amplitude of psi
    (stored in rad, the unit the FMU declares) in degrees, to the 4 digits printed."""
    report = (study / "report.md").read_text()
    assert "## Limit cycles (1 family)" in report and "| HB | V | amplitude of psi (deg) |" in report
    assert "HB 2: the family of HB 1 ends there" in report
    points = {round(pt["p"], 12): pt for pt in _read(study / "cycles" / "cycles_1.json")["points"]}
    rows = [line.split("|")[1:-1] for line in report.splitlines() if line.startswith("| 1 |")]
    assert len(rows) >= 5
    for _, v, amplitude, freq, _ in rows:
        pt = min(points.values(), key=lambda q: abs(q["p"] - float(v)))
        np.testing.assert_allclose(float(amplitude), np.degrees(pt["amplitude"]["psi"]),
                                   rtol=5e-4, atol=1e-12)
        np.testing.assert_allclose(float(freq), 1.0 / pt["period"], rtol=5e-4)


def test_boundary_is_the_region_the_hopf_curves_enclose(study: Path, trailing_wheel) -> None:
    """Fig. 7b from the Hopf curves (issue 19): every Hopf point of the sweep lies on a curve
    (within 1e-3 of the ranges: the polyline between curve points, spaced <= 0.05 of the
    ranges, deviates from the true curve by its curvature times the spacing squared), and
    the shaded region is the closed form's unstable set at every grid point farther than
    2 % of the box from a curve (closer, the 400-point shading grid decides)."""
    from harness.hopf_region import unstable_mask

    sweep = _read(study / "sweep.json")
    curves = [_read(f) for f in sorted(study.glob("hopf_curve_*.json"))]
    assert curves and (study / "boundary.png").exists()
    box = ((1.0, 80.0), (4.0, 10.0))
    span = np.array([79.0, 6.0])
    lines = [np.array([[pt["params"]["V"], pt["params"]["c"]] for pt in c["points"]]) for c in curves]
    dense = np.vstack([np.linspace(a, b, 50) for line in lines for a, b in zip(line[:-1], line[1:])])

    def distance(q: np.ndarray) -> float:
        return float(np.min(np.linalg.norm((dense - q) / span, axis=1)))

    for hb in sweep["boundary"]:
        assert distance(np.array([hb["V"], hb["c"]])) < 1e-3, hb
    # the report's check, against each curve's own crossing of the level: the 1e-6
    found = re.search(r"the sweep's (\d+) Hopf points lie on the curves within (\S+) of the V "
                      r"range", (study / "report.md").read_text())
    assert found and int(found[1]) == len(sweep["boundary"]) and float(found[2]) < 1e-6
    unstable = np.array([[0.5 * (lo + hi), b["fixed"]["c"]] for b in sweep["branches"]
                         for lo, hi in _unstable_intervals(b)])
    # inside the box: a point on its edge is on the region's edge too, neither in nor out
    X, Y = np.meshgrid(np.linspace(1.0, 80.0, 42)[1:-1], np.linspace(4.0, 10.0, 27)[1:-1])
    mask = unstable_mask(lines, box, unstable, X, Y)
    assert mask is not None
    checked = 0
    for v, c, shaded in zip(X.ravel(), Y.ravel(), mask.ravel()):
        if distance(np.array([v, c])) > 0.02:
            rate = max(trailing_wheel.eigenvalues(V=v, c=c).real)
            assert shaded == (rate > 0), (v, c, rate)
            checked += 1
    assert checked > 500


def _unstable_intervals(branch: dict) -> list[tuple[float, float]]:
    from harness.hopf_region import unstable_intervals

    return unstable_intervals(branch)
