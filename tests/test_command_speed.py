"""A small FMU's command costs little more than its imports (issue 16), checked without timing:
a command starts one isolation worker per FMU, however many branches it runs, and the worker
takes the parent's check of the model description; the figure is drawn by a process of its
own, so this process never imports matplotlib, and a failure there is said and keeps the
result files; the numbers are those of the in-process path, exactly."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from harness import figure_process
from harness.cli import main
from harness.fmi import archive, pool

BRANCH = ["--param", "c", "--start", "0.5", "--stop", "-0.5"]


def _numbers(folder: Path) -> dict:
    """branch.json without what varies from run to run (seconds)."""
    doc = json.loads((folder / "branch.json").read_text())
    del doc["diagnostics"]["seconds"]
    return doc


def test_isolated_continue_starts_one_worker_and_equals_the_in_process_numbers(oscillator_fmu, tmp_path):
    before = pool.started()
    assert main(["-q", "continue", str(oscillator_fmu), *BRANCH, "--out", str(tmp_path / "iso")]) == 0
    assert pool.started() - before == 1  # started early, then used: not a second one
    assert main(["-q", "continue", str(oscillator_fmu), *BRANCH, "--no-isolate",
                 "--out", str(tmp_path / "in")]) == 0
    assert pool.started() - before == 1
    isolated, in_process = _numbers(tmp_path / "iso"), _numbers(tmp_path / "in")
    assert [sp["label"] for sp in isolated["special"]] == ["HB"]
    assert isolated == in_process  # bit for bit: the same code in another process


def test_a_three_branch_sweep_starts_one_worker(oscillator_fmu, tmp_path):
    before = pool.started()
    assert main(["-q", "sweep", str(oscillator_fmu), *BRANCH, "--across", "k=1:2:3",
                 "--out", str(tmp_path / "sweep")]) == 0
    assert pool.started() - before == 1
    assert len(list((tmp_path / "sweep" / "branches").glob("*.json"))) == 3
    assert (tmp_path / "sweep" / "sweep.png").exists() and (tmp_path / "sweep" / "boundary.png").exists()


PROBE = """
import sys
from harness.cli import main
code = main({argv!r})
print(code, sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib')[:3])
"""


def test_continue_draws_its_figure_without_importing_matplotlib_here(oscillator_fmu, tmp_path):
    argv = ["-q", "continue", str(oscillator_fmu), *BRANCH, "--out", str(tmp_path)]
    done = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv)], capture_output=True,
                          text=True, check=True)
    assert done.stdout.split() == ["0", "[]"], done.stdout + done.stderr
    assert (tmp_path / "branch.png").stat().st_size > 0


def test_a_plotting_process_that_dies_is_an_error_that_keeps_the_results(
        oscillator_fmu, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(figure_process, "_COMMAND", "import sys; print('no figures today', "
                        "file=sys.stderr); sys.exit(3)")
    monkeypatch.setattr(figure_process, "_matplotlib_loaded", lambda: False)  # as in a command
    assert main(["-q", "continue", str(oscillator_fmu), *BRANCH, "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "fmubif continue: error: branch.png: the plotting process ended without drawing " \
           "(exit code 3: no figures today)" in err
    assert "`fmubif plot` draws them" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["branch.json", "timing.json"]
    monkeypatch.undo()
    assert main(["-q", "plot", str(tmp_path)]) == 0  # what the message says to do
    assert (tmp_path / "branch.png").exists()


def test_with_matplotlib_loaded_the_figure_is_drawn_here(oscillator_fmu, tmp_path, monkeypatch):
    """A script or a test session that drew before has paid for matplotlib: no process."""
    import matplotlib.figure  # noqa: F401

    def no_process() -> None:
        raise AssertionError("a plotting process was started")

    monkeypatch.setattr(figure_process, "FigureProcess", no_process)
    assert main(["-q", "continue", str(oscillator_fmu), *BRANCH, "--out", str(tmp_path)]) == 0
    assert (tmp_path / "branch.png").stat().st_size > 10_000


def test_a_figure_in_the_way_is_the_usual_error(oscillator_fmu, tmp_path, capsys):
    (tmp_path / "branch.png").write_bytes(b"an earlier figure")
    assert main(["-q", "continue", str(oscillator_fmu), *BRANCH, "--out", str(tmp_path)]) == 1
    assert "branch.png: a finished result is already there" in capsys.readouterr().err
    assert (tmp_path / "branch.png").read_bytes() == b"an earlier figure"


def test_an_adopted_check_is_not_made_again(oscillator_fmu, monkeypatch):
    record = archive.check_record(oscillator_fmu)
    monkeypatch.setattr(archive, "_ADOPTED", {})
    archive.adopt(record)

    def never(*args):
        raise AssertionError("checked again")

    monkeypatch.setattr(archive, "_checked", never)
    assert archive.check_fmu(oscillator_fmu).guid == record[1][0].guid


@pytest.mark.parametrize("name, expected", [("oscillator_fmu", True), ("trailing_wheel_fmu", False)])
def test_the_early_guess_of_isolation_is_the_policy(name, expected, request):
    from harness.fmi.isolation import should_isolate

    fmu = request.getfixturevalue(name)
    assert pool.isolated_by_default(fmu) is expected is should_isolate(archive.check_fmu(fmu))


def test_an_isolated_branch_makes_few_round_trips_per_newton_iteration(oscillator_fmu, monkeypatch):
    """A Jacobian is one request, the noise probe's f evaluations one batch: the worker is asked
    about 5 times per corrector iteration (f, jac_x, step checks), not once per FMI call."""
    from collections import Counter

    from harness.analysis import BranchRequest, run_branch
    from harness.fmi.isolation import IsolatedFmuSystem

    asked: Counter = Counter()
    exchange = IsolatedFmuSystem._exchange

    def counted(self, call, message, timeout):
        asked[call.split()[0]] += 1
        return exchange(self, call, message, timeout)

    monkeypatch.setattr(IsolatedFmuSystem, "_exchange", counted)
    run = run_branch(BranchRequest(oscillator_fmu, "c", 0.5, -0.5, isolate=True))
    iterations = run.branch.diagnostics["newton_iterations"]
    assert asked["jac_x"] == run.calls["jac_x"] and asked["jac_p"] == run.calls["jac_p"]
    assert sum(asked.values()) <= 6 * iterations + 20, (asked, iterations)
    assert sum(asked.values()) < run.calls["derivatives"] / 3  # the FMU's own calls
