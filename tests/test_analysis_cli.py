"""The analysis commands as a user runs them: exit codes, files, messages."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from harness.cli import main


def test_continue_writes_branch_and_prints_the_table(trailing_wheel_fmu: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    code = main(["--quiet", "continue", str(trailing_wheel_fmu), "--param", "V", "--start", "1",
                 "--stop", "80", "--set", "c3=1", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads((tmp_path / "branch.json").read_text())
    assert [s["label"] for s in doc["special"]] == ["HB", "HB"]
    code = main(["continue", str(trailing_wheel_fmu), "--param", "V", "--start", "1",
                 "--stop", "80", "--out", str(tmp_path), "--overwrite"])
    assert code == 0
    assert "HB" in capsys.readouterr().out


def test_continue_refuses_to_overwrite(trailing_wheel_fmu: Path, tmp_path: Path,
                                       capsys: pytest.CaptureFixture) -> None:
    args = ["--quiet", "continue", str(trailing_wheel_fmu), "--param", "V", "--start", "1",
            "--stop", "10", "--out", str(tmp_path)]
    assert main(args) == 0
    assert main(args) == 1
    assert "already there" in capsys.readouterr().err


def test_unknown_parameter_is_named_with_a_suggestion(trailing_wheel_fmu: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    code = main(["--quiet", "continue", str(trailing_wheel_fmu), "--param", "Vx", "--start", "1",
                 "--stop", "80", "--out", str(tmp_path)])
    assert code == 1
    err = capsys.readouterr().err
    assert "'Vx'" in err and "'V'" in err
    assert not (tmp_path / "branch.json").exists()


def test_point_budget_ends_the_branch_with_uz_and_keeps_it(trailing_wheel_fmu: Path, tmp_path: Path) -> None:
    assert main(["--quiet", "continue", str(trailing_wheel_fmu), "--param", "V", "--start", "1",
                 "--stop", "80", "--points", "4", "--out", str(tmp_path)]) == 2  # stopped early
    doc = json.loads((tmp_path / "branch.json").read_text())
    assert len(doc["points"]) >= 4 and doc["points"][-1]["label"] == "UZ"
    assert doc["points"][-1]["p"] < 80.0


def test_sweep_rejects_a_malformed_range(trailing_wheel_fmu: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["sweep", str(trailing_wheel_fmu), "--param", "V", "--start", "1", "--stop", "80",
              "--across", "c=4:10", "--out", str(tmp_path)])
    assert "NAME=LO:HI:N" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["continue", "sweep", "verify", "plot", "study"])
def test_every_command_has_help(command: str, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    assert "--out" in capsys.readouterr().out or command == "plot"


def test_verify_classifies_each_grid_point(trailing_wheel_fmu: Path, tmp_path: Path,
                                           trailing_wheel) -> None:
    """Two runs either side of the closed-form Hopf speed 4.77 at c = 7 (37 % away): 's' below,
    'u' above; verify.json in its schema; the runs' files in runs/."""
    code = main(["--quiet", "verify", str(trailing_wheel_fmu), "--grid", "V=3:15:2", "--grid", "c=7:7:1",
                 "--set", "c3=1", "--output", "psi", "--t-end", "1", "--touchdown", "2", "--jobs", "2", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads((tmp_path / "verify.json").read_text())
    assert doc["schema"] == "fmubif.verify/1" and doc["axes"] == ["V", "c"]
    assert [(r["V"], r["c"], r["verdict"]) for r in doc["runs"]] == [(3.0, 7.0, "s"), (15.0, 7.0, "u")]
    assert all(isinstance(r["growth_rate"], float) and r["seconds"] > 0 for r in doc["runs"])
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["V=15,c=7.json", "V=3,c=7.json"]
    assert (tmp_path / "verify.png").exists()


def test_verify_takes_one_or_two_grid_axes(trailing_wheel_fmu: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["verify", str(trailing_wheel_fmu), "--grid", "V=3:15:2", "--grid", "c=4:6:2",
              "--grid", "k=1:2:2", "--out", str(tmp_path)])
    assert "--grid" in capsys.readouterr().err and not (tmp_path / "verify.json").exists()


def test_plot_of_a_folder_without_results_says_so(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["plot", str(tmp_path)]) == 1
    assert "no branch.json, sweep.json, verify.json or cycles_<k>.json" in capsys.readouterr().err


def test_continue_needs_the_parameter_with_an_own_fmu(trailing_wheel_fmu: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["continue", str(trailing_wheel_fmu), "--out", str(tmp_path)])
    assert "--param and --start and --stop needed" in capsys.readouterr().err


def test_continue_without_an_fmu_runs_the_gear_with_the_study_defaults(tmp_path: Path) -> None:
    """The one NoseGear test here: no FMU given, so the embedded gear with the paper's case
    (Fz = 20 kN, leaking damper 0.03, V from 1 to 80 m/s); --set replaces one default. The
    gear is not calibrated yet, so only what holds for any gear is asserted."""
    code = main(["--quiet", "continue", "--set", "Fz=25000", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads((tmp_path / "branch.json").read_text())
    assert doc["fmu"]["model_name"] == "NoseGear" and doc["parameter"] == "V"
    assert doc["fixed"] == {"Fz": 25000.0, "damper_scale": 0.03}
    assert doc["points"][0]["p"] == 1.0 and doc["points"][-1]["p"] == 80.0
    assert doc["plot_state"] == "steering_angle"
