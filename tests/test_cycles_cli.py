"""`fmubif cycles` on TrailingWheel (c3 = 1: both Hopf points supercritical), each result
against something independent of the continuation: the closed form of docs/trailing_wheel.md
(critical speeds, frequencies, and the square-root law from l1 and the critical eigenvector of
the hand-written equations), a long time simulation, and an uninterrupted run."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from continuation.normal_form import first_lyapunov, hopf_eigenvectors
from continuation.periodic import _CycleContinuation
from continuation.system import ExtendedSystem, FunctionSystem
from harness.cli import main
from harness.fmi.isolation import open_system
from harness.timedomain import IntegratorOptions, simulate

C3 = {"c3": 1.0}


@pytest.fixture(scope="module")
def branch_dir(trailing_wheel_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("branch")
    assert main(["--quiet", "continue", str(trailing_wheel_fmu), "--param", "V", "--start", "1",
                 "--stop", "80", "--set", "c3=1", "--out", str(out), "--overwrite"]) == 0
    return out


@pytest.fixture(scope="module")
def cycles_dir(branch_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Both families, named: the second is the first's orbits traced back from V2."""
    out = tmp_path_factory.mktemp("cycles")
    assert main(["--quiet", "cycles", str(branch_dir), "--hopf", "1", "--hopf", "2", "--jobs",
                 "2", "--out", str(out)]) == 0
    return out


def family(folder: Path, k: int) -> dict:
    return json.loads((folder / f"cycles_{k}.json").read_text())


def column(doc: dict, key: str, state: str = "psi") -> np.ndarray:
    return np.array([pt[key][state] for pt in doc["points"]])


def test_each_family_runs_from_its_hopf_point_to_the_other(branch_dir: Path, cycles_dir: Path,
                                                           trailing_wheel) -> None:
    """Family 1 leaves V1 and ends where its amplitude returns to zero, at V2 (and family 2
    the other way), the end located to 1e-6 relative of the closed-form critical speeds (the
    location itself is exact to ~1e-13: Newton on the equilibria, Brent on the eigenvalue)."""
    v1, v2 = trailing_wheel.critical_speeds(**C3)
    for k, (start, end) in ((1, (v1, v2)), (2, (v2, v1))):
        doc = family(cycles_dir, k)
        assert doc["schema"] == "fmubif.cycles/1" and doc["finished"] is True
        assert doc["fmu"]["model_name"] == "TrailingWheel" and doc["hopf"]["index"] == k
        # the branch's fixed values (the FMU's start values), not only the family's parameter
        branch_fixed = json.loads((branch_dir / "branch.json").read_text())["fixed"]
        assert doc["fixed"] == branch_fixed and branch_fixed["c3"] == 1.0
        assert doc["diagnostics"]["success"] and doc["diagnostics"]["end"] == "hopf"
        first, last = doc["points"][0], doc["points"][-1]
        assert first["label"] == last["label"] == "HB"
        assert first["p"] == pytest.approx(start, rel=1e-6)
        assert last["p"] == pytest.approx(end, rel=1e-6)
        assert [s["label"] for s in doc["special"]] == ["HB", "HB"]  # no LPC where V turns
        assert all(last["amplitude"][s] == 0.0 for s in doc["state_names"])
        inner = column(doc, "amplitude")[1:-1]
        assert inner.min() > 0 and len(inner) > 10
        # supercritical at both ends: stable cycles, every multiplier resolved (nothing stiff)
        assert all(pt["stable"] and all(pt["resolved"]) for pt in doc["points"])
        p = np.array([pt["p"] for pt in doc["points"]])
        assert np.all(np.diff(p) * np.sign(end - start) > 0)  # never turning back
    assert (cycles_dir / "cycles.png").stat().st_size > 10_000


def test_by_default_a_hopf_point_where_a_family_ended_starts_none(
        branch_dir: Path, cycles_dir: Path, tmp_path: Path, capsys) -> None:
    """Without --hopf, family 1 ends at V2 (HB 2 of the branch) and HB 2 starts no family
    of its own: the same orbits, as family 2 of the named run shows. Its squared amplitudes
    (analytic in V through both Hopf points), interpolated by a cubic spline of family 1's
    at family 2's speeds, agree to 1e-3 of the largest; the spline's own error over family
    1's 4 m/s spacing sets that (measured below 2e-4)."""
    from scipy.interpolate import CubicSpline

    assert main(["cycles", str(branch_dir), "--out", str(tmp_path)]) == 0
    assert "HB 2: the family of HB 1 ends here, so it starts none" in capsys.readouterr().out
    assert (tmp_path / "cycles_1.json").exists() and not (tmp_path / "cycles_2.json").exists()
    one, two = family(tmp_path, 1), family(cycles_dir, 2)
    p1, p2 = (np.array([pt["p"] for pt in d["points"]]) for d in (one, two))
    a1, a2 = column(one, "amplitude"), column(two, "amplitude")
    branch = json.loads((branch_dir / "branch.json").read_text())
    v2 = [sp["p"] for sp in branch["special"] if sp["label"] == "HB"][1]
    assert [sp["label"] for sp in one["special"]] == ["HB", "HB"]
    assert one["special"][-1]["p"] == pytest.approx(v2, rel=1e-8)
    spline = CubicSpline(p1, a1 ** 2)
    inner = slice(1, -1)
    back = np.sqrt(np.maximum(spline(p2[inner]), 0.0))
    assert np.abs(back - a2[inner]).max() < 1e-3 * a1.max()


def test_plot_redraws_the_figure_from_the_files_in_degrees(cycles_dir: Path) -> None:
    """`fmubif plot` on a cycles folder draws cycles.png again (the branch found through the
    folder's manifest); psi is in rad, so the amplitudes are drawn in degrees, and the axes
    carry the units of the model description."""
    from harness.plots import figures

    (cycles_dir / "cycles.png").unlink()
    assert main(["--quiet", "plot", str(cycles_dir)]) == 0
    assert (cycles_dir / "cycles.png").stat().st_size > 10_000
    ax = figures(cycles_dir)["cycles"].axes[0]
    assert ax.get_xlabel() == "V (m/s)" and ax.get_ylabel() == "amplitude of psi (deg)"
    drawn = max(float(np.max(line.get_ydata(), initial=0.0)) for line in ax.get_lines())
    largest = max(column(family(cycles_dir, k), "amplitude").max() for k in (1, 2))
    assert drawn == pytest.approx(np.degrees(largest), rel=1e-12)


def test_periods_at_the_hopf_points(cycles_dir: Path, trailing_wheel) -> None:
    """At both ends the period is 2 pi / omega with omega^2 = a1 / a3 at that speed (closed
    form; to 1e-9, the location's accuracy); the first orbit, of amplitude ~1e-2 nominal and
    ~1e-5 m/s from onset, has the onset period to 1e-5 (measured 5e-7)."""

    def onset_period(v: float) -> float:
        q = trailing_wheel.params(V=v, **C3)
        return 2 * np.pi / np.sqrt((q["c"] * v + q["Cfa"] * q["e"] ** 2 + q["k"] * q["sigma"])
                                   / (q["Iz"] * q["sigma"]))

    for k in (1, 2):
        first, orbit, *_, last = family(cycles_dir, k)["points"]
        for hb in (first, last):
            assert hb["period"] == pytest.approx(onset_period(hb["p"]), rel=1e-9)
        assert orbit["period"] == pytest.approx(first["period"], rel=1e-5)


def square_root_law(trailing_wheel, v_c: float):
    """The amplitude of each state near the Hopf point v_c, from the hand-written equations:
    2 |q_i| sqrt(-sigma' (V - v_c) / (omega l1)) with |q| = 1, <p, q> = 1, l1 as normal_form
    computes it and sigma' = d Re(lambda) / dV (test_periodic_hopf_normal_form.py)."""
    system = FunctionSystem(lambda x, p: trailing_wheel.rhs(x, V=p[0], **C3), 3, ["V"],
                            jac_x=lambda x, p: trailing_wheel.jacobian(x, V=p[0], **C3))
    A = trailing_wheel.jacobian(np.zeros(3), V=v_c, **C3)
    omega = float(np.max(np.linalg.eigvals(A).imag))
    l1 = first_lyapunov(ExtendedSystem(system, np.array([v_c]), 0), np.zeros(3), v_c, A, omega)
    q, _ = hopf_eigenvectors(A, omega)
    h = 1e-5 * v_c
    sigma = [np.max(trailing_wheel.eigenvalues(V=v, **C3).real) for v in (v_c + h, v_c - h)]
    slope = (sigma[0] - sigma[1]) / (2 * h)
    return lambda v: 2 * np.abs(q)[None, :] * np.sqrt(-slope * (v - v_c) / (omega * l1))[:, None]


def test_square_root_law_near_each_hopf_point(cycles_dir: Path, trailing_wheel) -> None:
    """Within 1 % of the leading term on the points of each family within 2 % of its Hopf
    speed: the ratio is 1 + c (V - V_c) / V_c + ..., measured c = -0.22 (psi; Fy +0.15) at V1
    and +0.35 at V2, so at most 0.7 % off there; the first orbit, 1e-5 from onset, has it
    to 1e-4 (measured 4e-6)."""
    for k in (1, 2):
        doc = family(cycles_dir, k)
        v_c = doc["points"][0]["p"]
        law = square_root_law(trailing_wheel, v_c)
        near = [pt for pt in doc["points"][1:] if 0 < abs(pt["p"] - v_c) < 0.02 * v_c]
        assert len(near) >= 4
        p = np.array([pt["p"] for pt in near])
        amplitude = np.array([[pt["amplitude"][s] for s in doc["state_names"]] for pt in near])
        ratio = amplitude / law(p)
        assert np.abs(ratio - 1).max() < 0.01
        assert np.abs(ratio[0] - 1).max() < 1e-4  # the first orbit, closest to onset


@pytest.mark.parametrize("speed", [10.0, 30.0])
def test_amplitude_against_a_long_simulation(cycles_dir: Path, trailing_wheel_fmu: Path,
                                             speed: float) -> None:
    """At the family's point nearest `speed` (10.4 and 29.1 m/s): a 5 s BDF simulation
    (rtol 1e-8) from psi = 0.05 settles on the stable cycle (the radial multiplier is 0.66
    and 0.77 per period there: the start has decayed by 1e-8 and 4e-6); the half peak-to-peak
    swing of every state over the last 5 periods, sampled at 1/4000 of a period, is the
    cycle's amplitude to 1 % (measured: 8e-7)."""
    doc = family(cycles_dir, 1)
    pt = min(doc["points"], key=lambda q: abs(q["p"] - speed))
    v, period = pt["p"], pt["period"]
    with open_system(trailing_wheel_fmu, ["V"], {**C3, "V": v}) as system:
        x0 = np.array([0.05, 0.0, 0.0])
        t = np.arange(5.0 - 5 * period, 5.0, period / 4000)
        run = simulate(system, x0, np.array([v]), 5.0, t_eval=t,
                       options=IntegratorOptions(rtol=1e-8, atol=1e-10))
    assert run.success, run.message
    for i, name in enumerate(doc["state_names"]):
        swing = 0.5 * (run.x[i].max() - run.x[i].min())
        assert swing == pytest.approx(pt["amplitude"][name], rel=0.01)


def test_resume_after_a_budget_and_a_ctrl_c_gives_the_same_family(
        branch_dir: Path, cycles_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Out of points (exit 2, the points kept and marked unfinished), resumed and stopped by
    Ctrl-C (exit 130, every point found so far on disk, although the file of a growing family
    is rewritten only every CHECKPOINT_SECONDS), resumed again: the family of one
    uninterrupted run, point for point (from its checkpoint the run goes on exactly as it
    would have)."""
    args = ["cycles", str(branch_dir), "--hopf", "1", "--out", str(tmp_path)]
    assert main(["--quiet", *args, "--points", "6"]) == 2
    assert "stopped early" in capsys.readouterr().err
    partial = family(tmp_path, 1)
    assert partial["finished"] is False and "checkpoint" in partial
    assert len(partial["points"]) == 7 and partial["points"][-1]["label"] == "UZ"

    # Ctrl-C as a step begins, once the family has 14 points: where a signal sent on seeing
    # them in the file would come too late (the family ends first)
    correct = _CycleContinuation._correct
    found: list[int] = []

    def interrupted(run: _CycleContinuation, cur: object, ds: float) -> object:
        if len(run.branch.points) >= 14:
            found.append(len(run.branch.points))
            raise KeyboardInterrupt
        return correct(run, cur, ds)

    monkeypatch.setattr(_CycleContinuation, "_correct", interrupted)
    assert main(["--quiet", *args, "--resume"]) == 130
    monkeypatch.undo()
    on_disk = family(tmp_path, 1)
    assert on_disk["finished"] is False and len(on_disk["points"]) == found[0] == 14

    assert main(["--quiet", *args, "--resume"]) == 0
    resumed, whole = family(tmp_path, 1), family(cycles_dir, 1)
    assert resumed["finished"] is True
    assert [pt["label"] for pt in resumed["points"]] == [pt["label"] for pt in whole["points"]]
    for key in ("p", "period", "amplitude", "multipliers"):
        assert [pt[key] for pt in resumed["points"]] == [pt[key] for pt in whole["points"]]


@pytest.mark.parametrize("interval, rewrites", [(0.0, "every point"), (1e9, "the first point")])
def test_a_growing_family_file_is_rewritten_at_most_every_interval(
        branch_dir: Path, cycles_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        interval: float, rewrites: str) -> None:
    """With no interval the file is rewritten at every point the continuation reports, with an
    interval longer than the run at the first point only; the finished document follows
    either way, the same family as an uninterrupted run's."""
    import harness.cycles as cycles_module

    monkeypatch.setattr(cycles_module, "CHECKPOINT_SECONDS", interval)
    written: list[int] = []
    write = cycles_module.write_text_atomic

    def counting(path: Path, text: str, overwrite: bool = False) -> Path:
        written.append(len(json.loads(text)["points"]))
        return write(path, text, overwrite=overwrite)

    monkeypatch.setattr(cycles_module, "write_text_atomic", counting)
    assert main(["--quiet", "cycles", str(branch_dir), "--hopf", "1", "--out", str(tmp_path)]) == 0
    doc, whole = family(tmp_path, 1), family(cycles_dir, 1)
    assert doc["finished"] is True and [pt["p"] for pt in doc["points"]] == \
        [pt["p"] for pt in whole["points"]]
    first = len(doc["points"][:2])  # the first report: the Hopf point and the start orbit
    if rewrites == "every point":  # then each regular point's (a special one's comes with it)
        assert written[0] == first and len(written) > 20 and written == sorted(written)
    else:
        assert written == [first]


def test_resume_skips_finished_families(branch_dir: Path, cycles_dir: Path) -> None:
    before = {k: (cycles_dir / f"cycles_{k}.json").read_bytes() for k in (1, 2)}
    clock = time.perf_counter()
    assert main(["--quiet", "cycles", str(branch_dir), "--resume", "--out", str(cycles_dir)]) == 0
    assert time.perf_counter() - clock < 5
    assert all((cycles_dir / f"cycles_{k}.json").read_bytes() == before[k] for k in (1, 2))


def _branch_copy(branch_dir: Path, folder: Path, **fmu) -> Path:
    doc = json.loads((branch_dir / "branch.json").read_text())
    doc["fmu"].update(fmu)
    folder.mkdir()
    (folder / "branch.json").write_text(json.dumps(doc))
    return folder


def test_a_missing_or_changed_fmu_is_a_clear_error(branch_dir: Path, trailing_wheel_fmu: Path,
                                                   tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    moved = _branch_copy(branch_dir, tmp_path / "moved", path=str(tmp_path / "gone.fmu"))
    assert main(["cycles", str(moved), "--out", str(tmp_path / "a")]) == 1
    err = capsys.readouterr().err
    assert "gone.fmu" in err and "is not there" in err and "--fmu" in err
    # the FMU given where it now is, but another build of it (another GUID)
    copy = tmp_path / "TrailingWheel.fmu"
    shutil.copy(trailing_wheel_fmu, copy)
    rebuilt = _branch_copy(branch_dir, tmp_path / "rebuilt",
                           guid="{00000000-0000-0000-0000-000000000000}")
    assert main(["cycles", str(rebuilt), "--fmu", str(copy), "--out", str(tmp_path / "b")]) == 1
    err = capsys.readouterr().err
    assert str(copy) in err and "GUID" in err and "rebuilt or replaced" in err
    assert main(["cycles", str(tmp_path), "--out", str(tmp_path / "c")]) == 1
    assert "branch.json: no such file" in capsys.readouterr().err
    for out in "abc":
        assert not (tmp_path / out).exists()  # refused before anything was written


def test_usage_errors(branch_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for wrong, says in ((["--hopf", "3"], "Hopf points 1 to 2"),
                        (["--plot-state", "Fz"], "not a state"),
                        (["--ntst", "1"], "--ntst 1")):
        with pytest.raises(SystemExit):
            main(["cycles", str(branch_dir), *wrong, "--out", str(tmp_path)])
        assert says in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_help_names_the_options(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["cycles", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert all(option in out for option in ("BRANCH_DIR", "--hopf", "--points", "--ntst",
                                            "--jobs", "--resume", "--plot-state", "--out"))
