"""The validation cache (harness.fmi.archive): fmpy's strict validation of a model description
runs once per description text and fmpy version, on any machine-wide folder, and its verdict
(a warning or none) is the same read back as computed. Each test has its own cache folder."""
from __future__ import annotations

import io
import re
import warnings
import zipfile
from pathlib import Path

import pytest

from harness.errors import FmuValidationWarning
from harness.fmi import archive
from harness.fmi.embedded import embedded_fmu


def fmu_with(tmp_path: Path, name: str, rename: str | None = None) -> Path:
    """TrailingWheel.fmu, with its speed V renamed (a name its "structured" naming convention
    forbids, so that the strict validation fails) when `rename` is given."""
    with zipfile.ZipFile(embedded_fmu("TrailingWheel")) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    if rename is not None:
        xml = members["modelDescription.xml"].decode("utf-8")
        members["modelDescription.xml"] = re.sub(r'name="V"', f'name="{rename}"', xml,
                                                 count=1).encode("utf-8")
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as out:
        for member, data in members.items():
            out.writestr(member, data)
    path = tmp_path / name
    path.write_bytes(buffer.getvalue())
    return path


@pytest.fixture
def counted(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> list[Path]:
    """A fresh cache folder; the FMUs fmpy's strict validation runs on, in order."""
    monkeypatch.setenv(archive.CACHE_ENV, str(tmp_path / "cache"))
    runs: list[Path] = []
    strict = archive._strict_validation

    def counting(path: Path) -> str:
        runs.append(path)
        return strict(path)

    monkeypatch.setattr(archive, "_strict_validation", counting)
    archive._checked.cache_clear()
    return runs


def check(path: Path) -> list[str]:
    """check_fmu's validation warnings for path, with this process's own memory cleared."""
    archive._checked.cache_clear()
    archive._VALIDATION_WARNINGS.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        archive.check_fmu(path)
    return [str(w.message) for w in caught if issubclass(w.category, FmuValidationWarning)]


def test_a_description_is_validated_once_and_its_warning_comes_back(counted, tmp_path):
    bad = fmu_with(tmp_path, "bad.fmu", rename="V speed")
    first = check(bad)
    assert len(first) == 1 and '"V speed"' in first[0] and "structured" in first[0]
    assert check(bad) == first and counted == [bad]  # read back, not validated again
    copy = fmu_with(tmp_path, "copy.fmu", rename="V speed")  # another file, the same text
    assert check(copy) == [first[0].replace(str(bad), str(copy))] and counted == [bad]


def test_a_valid_description_is_kept_as_valid_and_another_text_is_validated(counted, tmp_path):
    good = fmu_with(tmp_path, "good.fmu")
    assert check(good) == [] and check(good) == [] and counted == [good]
    other = fmu_with(tmp_path, "other.fmu", rename="V_speed")  # a legal name: no warning
    assert check(other) == [] and counted == [good, other]


def test_off_validates_every_time(counted, tmp_path, monkeypatch):
    monkeypatch.setenv(archive.CACHE_ENV, "off")
    good = fmu_with(tmp_path, "good.fmu")
    check(good)
    check(good)
    assert counted == [good, good]
    assert not (tmp_path / "cache").exists()


def test_a_cache_that_cannot_be_written_only_costs_the_validation(counted, tmp_path,
                                                                   monkeypatch):
    blocker = tmp_path / "a file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(archive.CACHE_ENV, str(blocker))
    bad = fmu_with(tmp_path, "bad.fmu", rename="V speed")
    assert len(check(bad)) == 1 and len(check(bad)) == 1 and counted == [bad, bad]
