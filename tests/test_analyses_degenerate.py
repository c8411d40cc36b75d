"""The newer analyses (Hopf curves, limit-cycle families, the study's runs beside the curves,
its second model and its cycles phase) on the degenerate and neutral fixture FMUs, as a user
runs them: through `fmubif sweep --hopf-curves`, `fmubif cycles` and `fmubif study --config`.

Closed forms (tests/fixtures; see tests/test_vendor_answers.py):
  Oscillator   x' = v, m v' = -k (x - x0) - c v - c3 v^3: an HB at c = 0 for every k and m,
               omega = sqrt(k / m), so its Hopf curve in (c, k) is the line c = 0; eigenvalues
               (-c +- sqrt(c^2 - 4 k m)) / (2 m), growth rate -c / (2 m) when underdamped;
               l1 = -3 c3 omega / (2 m (1 + omega^2)) for |q| = 1. By averaging (the damping's
               work over a period x = a cos(omega t) vanishes: c <v^2> + c3 <v^4> = 0) its
               cycles have amplitude a = sqrt(-4 c / (3 c3 omega^2)) (1 + O(c^2)) and period
               2 pi / omega (1 + O(c^2)); with c3 = 0 it is a linear centre at c = 0, whose
               family is vertical: orbits of every amplitude at c = 0, each neutral.
  SpringChain  two undamped masses: every eigenvalue on the imaginary axis, no Hopf point.
  Stateless    no continuous states.
  Faulty       x1' = x2, x2' = -k x1 - c x2 with c >= 0 (its declared min): the trace -c
               never crosses zero inside the range, so it has no Hopf point to start a curve
               or a family from. Its injected failure (fault 5: every evaluation from then on
               returns fmi2Error, raised as FmiCallError) is therefore given to the Oscillator's
               curves and families by a wrapper that raises the same error after N calls.
The tests marked xfail reproduce wrong behaviour in files this test's author does not own;
each reason names the file and the function to change.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import re
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest

import harness.cycles as harness_cycles
import harness.hopf_curves as harness_hopf_curves
from continuation import CycleBranch
from harness.cli import main
from harness.errors import FmiCallError
from harness.fmi.isolation import open_system
from harness.hopf_region import sweep_unstable, unstable_intervals
from harness.study_cycles import cycles_table, vertical_spread
from harness.study_second import compare_boundaries, compare_section
from harness.verify import compare


def _read(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def _l1(omega: float) -> float:
    """The closed form of l1 at c3 = m = 1."""
    return -3.0 * omega / (2.0 * (1.0 + omega ** 2))


def _study_file(folder: Path, fmu: Path, body: str) -> Path:
    """A study file on `fmu` with the keys of `body` (TOML)."""
    path = folder / "study.toml"
    path.write_text(f'fmu = "{fmu}"\n{body}', encoding="utf-8")
    return path


# The Oscillator's study: c from 0.5 to -0.5 (the HB at 0), 2 levels of k, one grid run.
OSCILLATOR_STUDY = """parameter = "c"
start = 0.5
stop = -0.5
across = "k"
sweep = [1.0, 4.0, 2]
grid = [[0.4, 0.4, 1], [1.0, 1.0, 1]]
plot_state = "x"
cycles = "branch"
boundary_runs = 1
boundary_margin = 0.2
[values]
c3 = 1.0
[cycle_options]
points = 6
[verify]
output = "x"
"""


# ---- SpringChain: neutral everywhere, no Hopf point -------------------------------------

def test_a_neutral_sweep_has_no_hopf_curves_and_says_why(spring_chain_fd_fmu, tmp_path, capsys):
    """No HB, so no curve, and a line saying why (before: an empty table and nothing else);
    no unstable interval either (before: every neutral point counted as unstable, so the
    boundary figure shaded the whole box and the region's side was read from them)."""
    assert main(["sweep", str(spring_chain_fd_fmu), "--param", "k2", "--start", "0.5", "--stop",
                 "5", "--across", "k1=0.5:2:2", "--hopf-curves", "--out", str(tmp_path)]) == 0
    assert not list(tmp_path.glob("hopf_curve_*.json"))
    out = capsys.readouterr().out
    assert "no Hopf curves: no Hopf point (HB) on the 2 branches;" in out
    sweep = _read(tmp_path / "sweep.json")
    total = sum(len(b["points"]) for b in sweep["branches"])
    assert f"{total} of their {total} points are neutral" in out
    assert all(unstable_intervals(b) == [] for b in sweep["branches"])
    assert sweep_unstable(sweep).shape == (0, 2)


def test_cycles_of_a_neutral_branch_is_a_clear_error(spring_chain_fmu, tmp_path, capsys):
    assert main(["-q", "continue", str(spring_chain_fmu), "--param", "k2", "--start", "0.5",
                 "--stop", "5", "--out", str(tmp_path / "branch")]) == 0
    assert main(["cycles", str(tmp_path / "branch"), "--out", str(tmp_path / "cycles")]) == 1
    err = capsys.readouterr().err
    assert "branch.json: no Hopf point (HB) on the branch;" in err and "neutral" in err
    assert "no limit cycles are born on it" in err and not (tmp_path / "cycles").exists()


@pytest.fixture(scope="module")
def chain_study(spring_chain_fmu, tmp_path_factory) -> tuple[Path, str]:
    """The study of the chain (fixed 1 s window for the one run: its verdict is not tested)."""
    folder = tmp_path_factory.mktemp("chain")
    config = _study_file(folder, spring_chain_fmu, """parameter = "k2"
start = 0.5
stop = 5.0
across = "k1"
sweep = [0.5, 2.0, 2]
grid = [[1.0, 1.0, 1], [1.0, 1.0, 1]]
cycles = "all"
[verify]
t_end = 1.0
""")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["study", "--config", str(config), "--out", str(folder / "out"),
                     "--jobs", "1"]) == 0
    return folder / "out", out.getvalue()


def test_a_neutral_study_has_no_curves_no_cycles_and_says_why(chain_study):
    out, printed = chain_study
    assert _read(out / "hopf_curves.json")["files"] == []
    assert _read(out / "hopf_curves.json")["no_curve"] == []
    assert not (out / "cycles").exists() or not list((out / "cycles").rglob("cycles_*.json"))
    assert not (out / "boundary_runs.json").exists()
    assert "no Hopf curves and no limit cycles: no Hopf point (HB) on the 3 branches;" in printed
    assert "points are neutral" in printed
    # every figure the report shows is there (before: amplitude_map.png of no family)
    report = (out / "report.md").read_text(encoding="utf-8")
    shown = re.findall(r"!\[[^]]*\]\(([^)]+)\)", report)
    assert shown and [name for name in shown if not (out / name).exists()] == []


def test_a_neutral_study_report_says_why_there_are_no_curves(chain_study):
    """Before: only the count ('Hopf curves ...: 0'), not that every point is neutral."""
    report = (chain_study[0] / "report.md").read_text(encoding="utf-8")
    curves = report.split("## Hopf curves")[1].split("## ")[0]
    assert "neutral" in curves


# ---- Oscillator, c3 = 1: the closed forms ----------------------------------------------------

def test_the_hopf_curve_is_the_line_c_0_with_the_closed_form_l1(oscillator_fmu, tmp_path):
    """The curve from k = 1 to 4 at c = 0 (to 1e-12: the corrector's tolerance), omega =
    sqrt(k) and l1 = -3 omega / (2 (1 + omega^2)) at every point to 1e-6 relative (the normal
    form's Richardson-extrapolated differences are exact to ~1e-10 on a cubic), no
    codimension-2 point."""
    assert main(["-q", "sweep", str(oscillator_fmu), "--param", "c", "--start", "0.5", "--stop",
                 "-0.5", "--across", "k=1:4:2", "--set", "c3=1", "--hopf-curves",
                 "--out", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("hopf_curve_*.json")
    curve = _read(path)
    assert curve["diagnostics"]["success"]
    ks = [pt["params"]["k"] for pt in curve["points"]]
    assert min(ks) == pytest.approx(1.0, abs=1e-12) and max(ks) == pytest.approx(4.0, abs=1e-12)
    for pt in curve["points"]:
        omega = math.sqrt(pt["params"]["k"])
        assert abs(pt["params"]["c"]) < 1e-12 and pt["omega"] == pytest.approx(omega, rel=1e-8)
        assert pt["first_lyapunov"] == pytest.approx(_l1(omega), rel=1e-6)
        assert pt["label"] in (None, "EP", "UZ")


@pytest.mark.parametrize("variant", ["oscillator_fmu", "oscillator_fd_fmu"])
def test_cycles_follow_the_square_root_law(variant, request, tmp_path):
    """Amplitude of x sqrt(-4 c / 3) and period 2 pi (k = m = 1) to c^2 + 1e-6 relative: the
    averaging's next term is O(c^2) (measured 0.09 c^2), the collocation's error on a
    near-sinusoid below 1e-6; every orbit stable (l1 < 0), no fold."""
    fmu = request.getfixturevalue(variant)
    assert main(["-q", "continue", str(fmu), "--param", "c", "--start", "0.5", "--stop", "-0.5",
                 "--set", "c3=1", "--out", str(tmp_path / "branch")]) == 0
    assert main(["-q", "cycles", str(tmp_path / "branch"), "--points", "6",
                 "--out", str(tmp_path / "cycles")]) in (0, 2)  # 2: the point budget
    family = CycleBranch.from_dict(_read(tmp_path / "cycles" / "cycles_1.json"))
    onset = family.points[1:]  # after the HB itself
    assert len(onset) >= 4
    for pt in onset:
        tol = pt.p ** 2 + 1e-6
        assert pt.amplitude[0] == pytest.approx(math.sqrt(-4 * pt.p / 3), rel=tol)
        assert pt.period == pytest.approx(2 * math.pi, rel=tol)
    assert all(family.stable) and not family.special_of("LPC")
    assert vertical_spread(family) is None


# ---- Oscillator, c3 = 0: a linear centre ---------------------------------------------------

@pytest.fixture(scope="module", params=["oscillator_fmu", "oscillator_fd_fmu"])
def centre(request, tmp_path_factory) -> tuple[CycleBranch, str]:
    """The family born at the linear centre, 12 orbits, and what `fmubif cycles` said."""
    fmu = request.getfixturevalue(request.param)
    folder = tmp_path_factory.mktemp("centre")
    assert main(["-q", "continue", str(fmu), "--param", "c", "--start", "0.5",
                 "--stop", "-0.5", "--out", str(folder / "branch")]) == 0
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["-q", "cycles", str(folder / "branch"), "--points", "12",
                     "--out", str(folder / "cycles")]) == 2  # vertical: only the budget ends it
    return CycleBranch.from_dict(_read(folder / "cycles" / "cycles_1.json")), err.getvalue()


@pytest.fixture
def centre_family(centre) -> CycleBranch:
    return centre[0]


def test_the_family_of_a_linear_centre_is_vertical_and_neutral(centre_family):
    """Every orbit at c = 0 (within 1e-9: ten times the corrector's tolerance on c) while the
    amplitude grows, period 2 pi exactly (a linear oscillator's); the study's table calls
    them neutral and says why (before: 'stable' on some and not others, from multipliers
    1 +- 1e-15)."""
    family = centre_family
    assert np.max(np.abs(family.p)) < 1e-9 and family.amplitude[-1, 0] > 0.5
    np.testing.assert_allclose(family.period, 2 * np.pi, rtol=1e-9)
    spread = vertical_spread(family)
    assert spread is not None and spread < 1e-9
    table = cycles_table({1: family}, "x", {"x": "m"})
    rows = [line for line in table.splitlines() if line.startswith("| 1 |")]
    assert rows and all(line.endswith("| neutral |") for line in rows)
    assert "HB 1: a vertical family: c stays within" in table
    assert "its stability is neutral, not read from the multipliers" in table


def test_cycles_says_a_vertical_family_is_not_ended_by_more_points(centre):
    """Before: 'more with --resume and a larger --points', which never ends it."""
    err = centre[1]
    assert "the family of HB 1 stopped early: point budget of 12 reached; it is vertical" in err
    assert "more points will not end it" in err and "larger --points" not in err


def test_a_vertical_family_has_no_stability_or_folds_read_from_noise(centre_family):
    """Every orbit's second multiplier is 1 to 1e-15 and the tangent's parameter part 1e-14:
    neutral orbits (not stable) and no LPC read from those signs."""
    assert not any(centre_family.stable[1:]) and not centre_family.special_of("LPC")


# ---- Oscillator in a study: the runs beside a curve at c = 0 ---------------------------------

@pytest.fixture(scope="module")
def oscillator_study(oscillator_fd_fmu, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("oscillator")
    config = _study_file(folder, oscillator_fd_fmu, OSCILLATOR_STUDY)
    assert main(["-q", "study", "--config", str(config), "--out", str(folder / "out"),
                 "--jobs", "1"]) == 0
    return folder / "out"


def test_runs_beside_a_curve_at_zero_are_a_range_fraction_away(oscillator_study):
    """The curve crosses k = 2.5 at c = 0: 20 % of it is 0, so both runs sat on the curve and
    were 'm', '0 of 2 agree' (or 'both runs on one side'). Now they are 20 % of the c range
    (1) away, at c = -+0.2: unstable below, stable above, growth rate -c / 2 to 0.005 1/s (the
    fit's accuracy on TrailingWheel's runs)."""
    doc = _read(oscillator_study / "boundary_runs.json")
    assert not doc["skipped"] and not doc["failed"]
    runs = sorted(doc["runs"], key=lambda r: r["c"])
    assert [r["expected"] for r in runs] == ["u", "s"] and all(r["agrees"] for r in runs)
    for run in runs:
        assert abs(run["crossing"]) < 1e-12 and run["scale"] == pytest.approx(1.0)
        assert run["c"] == pytest.approx(run["crossing"] + run["offset"], abs=1e-12)
        assert abs(run["c"]) == pytest.approx(0.2) and run["k"] == pytest.approx(2.5)
        assert run["growth_rate"] == pytest.approx(-run["c"] / 2, abs=0.005)
    report = (oscillator_study / "report.md").read_text(encoding="utf-8")
    assert "**2 of 2 boundary runs agree with the curves.**" in report
    assert "-20% of the c range from c = " in report


def test_the_study_curve_and_cycles_match_the_closed_form(oscillator_study):
    """Finite-difference Jacobians: the same line c = 0, l1 to 1e-6; the branch's family is
    stable and not vertical, so its table reads its stability."""
    curve = _read(oscillator_study / "hopf_curve_1.json")
    for pt in curve["points"]:
        assert abs(pt["params"]["c"]) < 1e-12
        assert pt["first_lyapunov"] == pytest.approx(_l1(math.sqrt(pt["params"]["k"])), rel=1e-6)
    report = (oscillator_study / "report.md").read_text(encoding="utf-8")
    cycles = report.split("## Limit cycles")[1].split("## ")[0]
    assert "| yes |" in cycles and "vertical" not in cycles


def test_a_second_model_without_curves_is_said_so(oscillator_study):
    """boundary_compare with a second model that has no curve: the table says 'none' and a
    line says why (before: 'none in common', as if the curves missed each other)."""
    first = [_read(oscillator_study / "hopf_curve_1.json")]
    doc = compare_boundaries(first, [], "c", "k", ((-0.5, 0.5), (1.0, 4.0)), ("A", "B"))
    assert doc["curves"] == [{"first": 1, "second": None}] and doc["largest"] is None
    text = "\n".join(compare_section(doc, {"fmu": "B.fmu", "branches": 2, "curves": 0,
                                           "notes": []}))
    assert "| 1 | none | - | - | - | - |" in text
    assert "The second model has no Hopf curve, so the boundaries cannot be set side" in text
    neither = compare_boundaries([], [], "c", "k", ((-0.5, 0.5), (1.0, 4.0)), ("A", "B"))
    text = "\n".join(compare_section(neither, {"fmu": "B.fmu", "branches": 2, "curves": 0,
                                               "notes": []}))
    assert "Neither model has a Hopf curve, so" in text and "| curve |" not in text


def test_the_distance_to_a_hopf_point_at_zero_is_finite(oscillator_study):
    """An HB at c = 4e-17: the run's distance to it in units of the c range, as the runs
    beside a curve at zero are placed (before: relative to 4e-17 itself, 1e17 %)."""
    sweep = _read(oscillator_study / "sweep.json")
    (row,) = compare(_read(oscillator_study / "verify.json"), sweep)
    points = [pt["p"] for b in sweep["branches"] for pt in b["points"]]
    hopf = [s["p"] for b in sweep["branches"] for s in b["special"] if s["label"] == "HB"]
    expected = min(abs(row.point["c"] - e) for e in hopf) / (max(points) - min(points))
    assert row.distance == pytest.approx(expected, rel=1e-9) and row.distance < 1


def test_a_marginal_run_on_a_neutral_branch_agrees():
    """Between neutral points the continuation predicts neutral, and a run's honest 'm'
    agrees with it (before: predicted stable or unstable, so it disagreed)."""
    branch = {"fixed": {"k1": 1.0}, "points": [
        {"p": p, "stable": False, "stability": "neutral", "label": None} for p in (1.0, 2.0, 3.0)]}
    verify = {"axes": ["k2", "k1"], "runs": [{"k2": 2.0, "k1": 1.0, "verdict": "m"}]}
    (row,) = compare(verify, {"parameter": "k2", "across": "k1", "branches": [branch]})
    assert row.agrees


# ---- Stateless and other input refused before any work ---------------------------------------

def test_a_study_of_a_stateless_fmu_is_refused_before_any_work(stateless_fmu, tmp_path, capsys):
    """Before: the error came after the manifest was written, so the same command again
    said 'the manifest of earlier work is already there'."""
    config = _study_file(tmp_path, stateless_fmu, """parameter = "a"
start = 0.0
stop = 1.0
across = "y"
sweep = [0.0, 1.0, 2]
grid = [[0.0, 1.0, 1], [0.0, 1.0, 1]]
""")
    for _ in range(2):
        assert main(["study", "--config", str(config), "--out", str(tmp_path / "out")]) == 1
        err = capsys.readouterr().err
        assert f"{stateless_fmu}: it has no continuous states" in err
    assert not (tmp_path / "out").exists()


def test_a_stateless_second_model_is_refused_before_any_work(stateless_fmu, tmp_path, capsys):
    assert main(["study", "--model", "TrailingWheel", "--second-model", str(stateless_fmu),
                 "--out", str(tmp_path / "out")]) == 1
    assert f"{stateless_fmu}: it has no continuous states" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_study_file_sweeping_its_own_parameter_is_an_error(oscillator_fmu, tmp_path, capsys):
    """Before: a ValueError traceback from the time-domain grid, after the manifest."""
    config = _study_file(tmp_path, oscillator_fmu, OSCILLATOR_STUDY.replace('across = "k"',
                                                                            'across = "c"'))
    assert main(["study", "--config", str(config), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert f"{config}: key 'across': 'c' is the primary parameter" in err
    assert not (tmp_path / "out").exists()


# ---- failures mid-way (the Faulty FMU's fault 5, on the Oscillator's curves and families) ----

class FailAfter:
    """A System that raises the FmiCallError of an FMU whose evaluations fail (Faulty's fault
    5) once `calls` evaluations are spent."""

    EVALUATIONS = ("f", "jac_x", "jac_p", "f_many", "linearise_many")

    def __init__(self, system: Any, calls: int) -> None:
        self._system, self._left = system, calls

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._system, name)
        if name not in self.EVALUATIONS:
            return attr

        def evaluate(*args: Any, **kwargs: Any) -> Any:
            self._left -= 1
            if self._left < 0:
                raise FmiCallError(self._system.model.path, "fmi2GetDerivatives", 3,
                                   ["injected failure"])
            return attr(*args, **kwargs)

        return evaluate


def _failing(calls: int) -> Any:
    """`open_system` with every System it opens failing after `calls` evaluations."""
    @contextlib.contextmanager
    def opener(*args: Any, **kwargs: Any) -> Iterator[FailAfter]:
        with open_system(*args, **kwargs) as system:
            yield FailAfter(system, calls)
    return opener


def test_a_curve_failing_mid_way_is_reported_and_kept(oscillator_fmu, tmp_path, monkeypatch,
                                                      capsys):
    monkeypatch.setattr(harness_hopf_curves, "open_system", _failing(150))
    assert main(["sweep", str(oscillator_fmu), "--param", "c", "--start", "0.5", "--stop",
                 "-0.5", "--across", "k=1:4:2", "--set", "c3=1", "--hopf-curves",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "fmubif sweep: Hopf curve 1 failed:" in err and "injected failure" in err
    curve = _read(tmp_path / "hopf_curve_1.json")
    assert not curve["diagnostics"]["success"] and len(curve["points"]) >= 2
    assert f"its {len(curve['points'])} points are kept" in err
    for pt in curve["points"]:  # what was computed before the failure is right
        assert abs(pt["params"]["c"]) < 1e-12
        assert pt["omega"] == pytest.approx(math.sqrt(pt["params"]["k"]), rel=1e-8)


def test_a_study_goes_on_past_a_failing_curve_and_family(oscillator_fd_fmu, tmp_path,
                                                         monkeypatch):
    monkeypatch.setattr(harness_hopf_curves, "open_system", _failing(150))
    monkeypatch.setattr(harness_cycles, "open_system", _failing(30))
    config = _study_file(tmp_path, oscillator_fd_fmu,
                         OSCILLATOR_STUDY.replace("boundary_runs = 1", "boundary_runs = 0"))
    assert main(["-q", "study", "--config", str(config), "--out", str(tmp_path / "out"),
                 "--jobs", "1"]) == 0
    out = tmp_path / "out"
    curves = [_read(out / name) for name in _read(out / "hopf_curves.json")["files"]]
    assert curves and not any(c["diagnostics"]["success"] for c in curves)
    assert all(len(c["points"]) >= 2 for c in curves)
    family = _read(out / "cycles" / "cycles_1.json")
    assert not family["diagnostics"]["success"] and len(family["points"]) >= 2
    assert "injected failure" in family["diagnostics"]["message"]
    report = (out / "report.md").read_text(encoding="utf-8")
    assert report.split("## Hopf curves")[1].count("injected failure") >= len(curves)
    assert "injected failure" in report.split("## Limit cycles")[1].split("## ")[0]
    assert len(_read(out / "verify.json")["runs"]) == 1  # the phases after them ran


@pytest.fixture(scope="module")
def faulty_second(oscillator_fd_fmu, tmp_path_factory) -> Path:
    """The Oscillator's study (c3 = 0, k = 1..1.3) with Faulty as its second model (the same
    c and k), whose every evaluation fails from its 100th on (fault 5)."""
    from fixtures.faulty_fmu import faulty_fmu

    folder = tmp_path_factory.mktemp("second")
    body = (OSCILLATOR_STUDY.replace("c3 = 1.0\n", "").replace("[1.0, 4.0, 2]", "[1.0, 1.3, 2]")
            .replace('cycles = "branch"', 'cycles = "none"')
            .replace("boundary_runs = 1", "boundary_runs = 0"))
    body = body.replace('plot_state = "x"\n', f'plot_state = "x"\nsecond_model = '
                        f'"{faulty_fmu(Path(__file__).parent / ".cache")}"\n')
    config = _study_file(folder, oscillator_fd_fmu,
                         body + "[second_values]\nfault = 5.0\nfault_at = 100.0\n")
    assert main(["-q", "study", "--config", str(config), "--out", str(folder / "out"),
                 "--jobs", "1"]) == 0
    return folder / "out"


def test_a_failing_second_model_keeps_its_branches_and_the_study_goes_on(faulty_second):
    second = _read(faulty_second / "second" / "sweep.json")
    assert len(second["branches"]) == 2
    for branch in second["branches"]:
        assert not branch["diagnostics"]["success"] and len(branch["points"]) >= 2
        assert "injected failure" in branch["diagnostics"]["message"]
    compared = _read(faulty_second / "boundary_compare.json")
    assert compared["curves"] == [{"first": 1, "second": None}]
    report = (faulty_second / "report.md").read_text(encoding="utf-8")
    assert "The second model has no Hopf curve, so the boundaries cannot be" in report
    assert "## Cost" in report


def test_a_failing_second_model_is_reported_with_its_reason(faulty_second):
    """Before: the report listed branches that raised, not those that stopped early."""
    report = (faulty_second / "report.md").read_text(encoding="utf-8")
    assert "injected failure" in report.split("## Second model")[1]


def test_a_linear_hopf_curve_has_no_generalised_hopf_point(faulty_second):
    """The first model's curve, c3 = 0: l1 = 0 all along c = 0, so no GH (before: 6 on
    k = 1..1.3, 20 on k = 1..4, each the sign of l1's rounding noise)."""
    curve = _read(faulty_second / "hopf_curve_1.json")
    assert all(abs(pt["first_lyapunov"]) < 1e-9 for pt in curve["points"])  # 0, to noise
    assert [pt["label"] for pt in curve["points"] if pt["label"] == "GH"] == []
