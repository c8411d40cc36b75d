"""Study files (`fmubif study --config FILE`, `--write-config`): the embedded models' plans
round-trip through the TOML text; a reduced TrailingWheel study run from the study file
gives the same results as the built-in plan; bad study files name the file, the key and the
closest valid names."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest

from harness.cli import main
from harness.errors import StudyFileError
from harness.fmi.embedded import embedded_fmu
from harness.settle import SettleOptions
from harness.study import PLANS
from harness.study_file import OPTIONS, read_config, write_config
from harness.timedomain import IntegratorOptions, WindowOptions
from harness.verify import VerifyOptions

REDUCED = ["--across", "c=4:10:3", "--grid", "V=3:63:3", "--grid", "c=4:10:2"]


def _read(path: Path) -> dict:
    return json.loads(path.read_text())


def _write_config(capsys: pytest.CaptureFixture, *args: str) -> str:
    capsys.readouterr()
    assert main(["study", *args, "--write-config"]) == 0
    return capsys.readouterr().out


def test_every_option_has_a_key_with_a_comment() -> None:
    for table, cls in (("verify", VerifyOptions), ("verify.window", WindowOptions),
                       ("verify.settle", SettleOptions),
                       ("verify.settle.integrator", IntegratorOptions), ("settle", SettleOptions),
                       ("settle.integrator", IntegratorOptions)):
        nested = {f.name for f in dataclasses.fields(cls) if dataclasses.is_dataclass(f.default)}
        assert set(OPTIONS[table]) | nested == {f.name for f in dataclasses.fields(cls)}, table


@pytest.mark.parametrize("model", sorted(PLANS))
def test_written_config_reads_back_to_the_same_plan(model: str, tmp_path: Path) -> None:
    text = write_config(PLANS[model], embedded_fmu(model))
    assert text.count("\n# ") + text.startswith("# ") >= 25  # a comment line per key
    (tmp_path / "study.toml").write_text(text)
    assert read_config(tmp_path / "study.toml") == (embedded_fmu(model), PLANS[model])


def test_relative_fmu_path_is_relative_to_the_study_file(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    shutil.copy(embedded_fmu("TrailingWheel"), tmp_path / "TrailingWheel.fmu")
    text = _write_config(capsys, "--model", "TrailingWheel").replace(
        f'fmu = "{embedded_fmu("TrailingWheel")}"', 'fmu = "TrailingWheel.fmu"')
    (tmp_path / "sub").mkdir()
    (tmp_path / "study.toml").write_text(text)
    fmu, plan = read_config(tmp_path / "study.toml")
    assert fmu == tmp_path / "TrailingWheel.fmu" and plan == PLANS["TrailingWheel"]


def test_study_file_reproduces_the_built_in_study(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    """The reduced TrailingWheel study twice: from the built-in plan with --across/--grid, and
    from the --write-config defaults edited by hand to the same reduction. The same files,
    boundary, verdicts, growth rates and report (but for the cost, which is timing)."""
    builtin, from_file = tmp_path / "builtin", tmp_path / "from_file"
    assert main(["--quiet", "study", "--model", "TrailingWheel", "--out", str(builtin),
                 "--jobs", "2", *REDUCED]) == 0
    text = _write_config(capsys, "--model", "TrailingWheel")
    edited = text.replace("sweep = [4.0, 10.0, 7]", "sweep = [4.0, 10.0, 3]").replace(
        "grid = [[3.0, 63.0, 6], [4.0, 10.0, 5]]", "grid = [[3.0, 63.0, 3], [4.0, 10.0, 2]]")
    assert edited.count("10.0, 3]") == 1 and "[4.0, 10.0, 2]]" in edited
    config = tmp_path / "study.toml"
    config.write_text(edited)
    # the same reduction through --write-config's own --across/--grid gives the same file
    assert _write_config(capsys, "--model", "TrailingWheel", *REDUCED) == edited
    assert main(["--quiet", "study", "--config", str(config), "--out", str(from_file),
                 "--jobs", "2"]) == 0

    files = lambda folder: sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))
    assert files(builtin) == files(from_file)
    assert _read(builtin / "manifest.json") == _read(from_file / "manifest.json")
    assert _read(builtin / "sweep.json")["boundary"] == _read(from_file / "sweep.json")["boundary"]
    assert len(_read(builtin / "sweep.json")["boundary"]) >= 3
    runs = [[(r["V"], r["c"], r["verdict"], r["growth_rate"]) for r in _read(f / "verify.json")["runs"]]
            for f in (builtin, from_file)]
    assert runs[0] == runs[1] and len(runs[0]) == 6
    report = [(f / "report.md").read_text().split("## Cost")[0] for f in (builtin, from_file)]
    assert report[0] == report[1] and "Stability study of TrailingWheel" in report[0]


@pytest.fixture
def good(tmp_path: Path, capsys: pytest.CaptureFixture) -> str:
    return _write_config(capsys, "--model", "TrailingWheel")


@pytest.mark.parametrize("old, new, words", [
    ("sweep = ", "sweeep = ", ["key 'sweeep'", "unknown key", "did you mean 'sweep'"]),
    ("t_end = ", "t_ned = ", ["key 'verify.t_ned'", "did you mean 't_end'"]),
    ("rtol = ", "rtoll = ", ["key 'settle.integrator.rtoll'", "did you mean 'rtol'"]),
    ('across = "c"', 'across = "cc"', ["key 'across'", "variable 'cc'", "did you mean 'c'"]),
    ("c3 = 1.0", "c33 = 1.0", ["key 'values.c33'", "variable 'c33'", "did you mean 'c3'"]),
    ('output = "psi"', 'output = "psii"', ["key 'verify.output'", "did you mean 'psi'"]),
    ("fmus/TrailingWheel.fmu", "fmus/TrailingWhel.fmu",
     ["key 'fmu'", "TrailingWhel.fmu: no such file or folder", "did you mean 'TrailingWheel.fmu'"]),
    ("samples = 4000", "samples = 4000.5", ["key 'verify.samples'", "expected an integer"]),
])
def test_bad_study_file_names_the_file_the_key_and_a_suggestion(
        good: str, old: str, new: str, words: list[str], tmp_path: Path,
        capsys: pytest.CaptureFixture) -> None:
    assert old in good
    config = tmp_path / "bad.toml"
    config.write_text(good.replace(old, new, 1))
    with pytest.raises(StudyFileError) as info:
        read_config(config)
    message = str(info.value)
    assert message.startswith(f"{config}: ")
    for word in words:
        assert word in message, (word, message)
    capsys.readouterr()
    assert main(["--quiet", "study", "--config", str(config), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("fmubif study: error: ") and message in err
    assert not (tmp_path / "out").exists()


def test_missing_key_and_missing_file(good: str, tmp_path: Path) -> None:
    config = tmp_path / "short.toml"
    config.write_text("\n".join(l for l in good.splitlines() if not l.startswith("stop =")))
    with pytest.raises(StudyFileError, match=r"key 'stop': missing"):
        read_config(config)
    with pytest.raises(StudyFileError, match="no such study file"):
        read_config(tmp_path / "nothing.toml")


def test_model_and_config_together_are_refused(good: str, tmp_path: Path) -> None:
    (tmp_path / "study.toml").write_text(good)
    with pytest.raises(SystemExit) as info:
        main(["study", "--config", str(tmp_path / "study.toml"), "--model", "NoseGear"])
    assert info.value.code == 2


def test_study_file_of_the_embedded_gear_reproduces_its_study(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture) -> None:
    """The embedded gear's study (reduced to 3 loads and 6 runs to keep the test short) from
    the built-in plan and from the study file --write-config prints for the same reduction:
    the same boundary, verdicts and growth rates, and the same report but for its timings."""
    reduced = ["--across", "Fz=10000:30000:3", "--grid", "V=5:65:3", "--grid", "Fz=10000:30000:2",
               "--cycles", "none", "--no-hopf-curves"]  # minutes on the gear; tested on TrailingWheel
    builtin, from_file = tmp_path / "builtin", tmp_path / "from_file"
    assert main(["--quiet", "study", "--model", "NoseGear", "--out", str(builtin), "--jobs", "2",
                 *reduced]) == 0
    config = tmp_path / "gear.toml"
    config.write_text(_write_config(capsys, "--model", "NoseGear", *reduced))
    assert main(["--quiet", "study", "--config", str(config), "--out", str(from_file),
                 "--jobs", "2"]) == 0
    boundary = [_read(f / "sweep.json")["boundary"] for f in (builtin, from_file)]
    assert boundary[0] == boundary[1] and len(boundary[0]) >= 4
    runs = [[(r["V"], r["Fz"], r["verdict"], r["growth_rate"]) for r in _read(f / "verify.json")["runs"]]
            for f in (builtin, from_file)]
    assert runs[0] == runs[1] and len(runs[0]) == 6
    report = [(f / "report.md").read_text().split("## Cost")[0] for f in (builtin, from_file)]
    assert report[0] == report[1] and "Stability study of NoseGear" in report[0]
