"""`fmubif info` and `fmubif settle`: output, result file, one-line errors with exit code 1."""
import json

import pytest

from harness.cli import main
from harness.cli.arguments import parse_assignment
from harness.cli.fmu_commands import COMMANDS


def test_commands_registry():
    assert [c.name for c in COMMANDS] == ["info", "settle"]


def test_info(trailing_wheel_fmu, capsys):
    assert main(["info", str(trailing_wheel_fmu)]) == 0
    out = capsys.readouterr().out
    assert "FMI version    2.0" in out and "kinds          ModelExchange" in out
    assert "providesDirectionalDerivative=True" in out and "canGetAndSetFMUstate=True" in out
    assert "states (3):" in out and "psi_dot" in out and "nominal=1000" in out
    assert "V " in out and "causality=parameter" in out and "variability=tunable" in out
    assert "start=2000" in out and "outputs (1): Mz" in out


def test_info_of_a_vendor_fmu_warns_on_one_line(vendor_fmus, capsys):
    assert main(["info", str(vendor_fmus["Mass_Damper"])]) == 0
    captured = capsys.readouterr()
    assert "kinds          ModelExchange, CoSimulation" in captured.out
    assert "variability=fixed" in captured.out and "spring.c" in captured.out
    warning_lines = [l for l in captured.err.splitlines() if "strict validation" in l]
    assert len(warning_lines) == 1 and "Mass_Damper.fmu" in warning_lines[0]


def test_settle_writes_the_equilibrium(trailing_wheel_fmu, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--quiet", "settle", str(trailing_wheel_fmu), "--set", "V=3.5", "--set", "c=9",
                 "--out", str(out)]) == 0
    record = json.loads((out / "equilibrium.json").read_text())
    assert record["schema"] == "fmubif.equilibrium/1"
    assert record["fmu"]["model_name"] == "TrailingWheel" and record["fmu"]["guid"].startswith("{")
    assert record["parameters"] == {"V": 3.5, "c": 9.0}
    assert record["state_names"] == ["psi", "psi_dot", "Fy"]
    assert max(abs(v) for v in record["x"]) < 1e-10 and record["residual"] < 1e-9
    assert record["seconds"] > 0 and record["calls"]["f"] > 0
    assert capsys.readouterr().out == ""  # --quiet
    # a second run refuses to overwrite, before simulating
    assert main(["-q", "settle", str(trailing_wheel_fmu), "--set", "V=3.5", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a finished result is already there" in err[0]
    assert main(["-q", "settle", str(trailing_wheel_fmu), "--set", "V=4", "--out", str(out),
                 "--overwrite"]) == 0
    assert json.loads((out / "equilibrium.json").read_text())["parameters"] == {"V": 4.0}


def test_settle_with_a_pinned_state(trailing_wheel_fmu, tmp_path):
    """psi pinned at 0.01: psi_dot' = 0 and Fy' = 0 solved for (psi_dot, Fy) with psi imposed."""
    assert main(["-q", "settle", str(trailing_wheel_fmu), "--set", "psi=0.01", "--out", str(tmp_path)]) == 0
    record = json.loads((tmp_path / "equilibrium.json").read_text())
    assert record["state_names"] == ["psi_dot", "Fy"] and record["parameters"]["psi"] == 0.01
    assert record["residual"] < 1e-9


@pytest.mark.parametrize("argv, message", [
    (["settle", "{fmu}", "--set", "V", "--out", "{out}"], "expected NAME=VALUE, got 'V'"),
    (["settle", "{fmu}", "--set", "V=fast", "--out", "{out}"], "V: value 'fast' is not a number"),
    (["settle", "{fmu}", "--set", "V=1", "--set", "V=2", "--out", "{out}"], "--set V given twice"),
])
def test_bad_set_is_a_usage_error(trailing_wheel_fmu, tmp_path, capsys, argv, message):
    argv = [a.format(fmu=trailing_wheel_fmu, out=tmp_path) for a in argv]
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2 and message in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["info", "{tmp}/missing.fmu"], "missing.fmu: no such file or folder"),
    (["settle", "{fmu}", "--set", "Vx=3", "--out", "{tmp}"], "variable 'Vx': no such variable in the model "
                                                             "description; did you mean 'V'?"),
    (["settle", "{fmu}", "--set", "Iz=-1", "--out", "{tmp}"], "Iz = -1 is outside its range"),
])
def test_errors_are_one_line_without_traceback(trailing_wheel_fmu, tmp_path, capsys, argv, message):
    argv = [a.format(fmu=trailing_wheel_fmu, tmp=tmp_path) for a in argv]
    assert main(["-q", *argv]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]
    assert err[0].startswith(f"fmubif {argv[0]}: error: ")


def test_verbose_shows_the_fmu_log(trailing_wheel_fmu, tmp_path, capsys):
    assert main(["--verbose", "settle", str(trailing_wheel_fmu), "--set", "Iz=-1", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "ERROR harness.fmu.TrailingWheel: [logStatusError] Iz = -1" in err


def test_parse_assignment():
    assert parse_assignment(" damper.d = 1e3") == ("damper.d", 1000.0)


def test_settle_in_a_worker_process_gives_the_same_equilibrium(trailing_wheel_fmu, tmp_path) -> None:
    """--isolate runs the FMU in a worker process; the equilibrium is the same to the bit."""
    import json

    from harness.cli import main

    for flag, folder in (("--isolate", "iso"), ("--no-isolate", "inproc")):
        assert main(["--quiet", "settle", str(trailing_wheel_fmu), "--set", "V=3",
                     "--out", str(tmp_path / folder), flag]) == 0
    a, b = (json.loads((tmp_path / f / "equilibrium.json").read_text()) for f in ("iso", "inproc"))
    assert a["x"] == b["x"] and a["residual"] == b["residual"]
