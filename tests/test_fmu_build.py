"""Every FMU installed with fmubif: archive layout, self-contained binary, exported symbols,
model description generated from the same table as the binary (GUID agreement), and fmpy's
validation."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from harness.fmi.embedded import embedded_fmus

FMUS = embedded_fmus()
# The 25 common, 10 Model Exchange and 9 Co-Simulation functions of FMI 2.0: every FMU has
# both interfaces in one binary (fmpy loads all the functions of the interface it uses).
FMI2_FUNCTIONS = 25 + 10 + 9


@pytest.fixture(params=sorted(FMUS), scope="module")
def unpacked(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    name = request.param
    folder = tmp_path_factory.mktemp(name)
    with zipfile.ZipFile(FMUS[name]) as z:
        files = [n for n in z.namelist() if not n.endswith("/")]
        assert sorted(files) == sorted(["modelDescription.xml", f"binaries/linux64/{name}.so"])
        z.extractall(folder)
    return name, folder


def test_the_embedded_models_are_installed() -> None:
    assert {"TrailingWheel", "TrailingWheelDeg"} <= set(FMUS)


def test_binary_needs_only_the_c_runtime(unpacked: tuple[str, Path]) -> None:
    name, folder = unpacked
    ldd = subprocess.run(["ldd", str(folder / "binaries/linux64" / f"{name}.so")],
                         capture_output=True, text=True, check=True).stdout
    libs = {line.split()[0] for line in ldd.strip().splitlines()}
    allowed = {"linux-vdso.so.1", "libm.so.6", "libc.so.6", "/lib64/ld-linux-x86-64.so.2"}
    assert libs <= allowed, ldd
    assert "sundials" not in ldd


def test_binary_exports_exactly_the_fmi2_functions(unpacked: tuple[str, Path]) -> None:
    name, folder = unpacked
    nm = subprocess.run(["nm", "-D", "--defined-only", str(folder / "binaries/linux64" / f"{name}.so")],
                        capture_output=True, text=True, check=True).stdout
    symbols = [line.split()[-1] for line in nm.strip().splitlines()]
    assert len(symbols) == FMI2_FUNCTIONS
    assert all(s.startswith("fmi2") for s in symbols), symbols


def test_guid_of_description_is_accepted_by_binary(unpacked: tuple[str, Path]) -> None:
    """The binary refuses a GUID other than its own, so instantiating with the description's
    GUID proves both came from the same variable table."""
    name, folder = unpacked
    md = fmpy.read_model_description(str(folder))
    fmu = fmpy.fmi2.FMU2Model(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=name,
                              instanceName="guid")
    fmu.instantiate()
    fmu.freeInstance()
    wrong = fmpy.fmi2.FMU2Model(guid="{00000000-0000-0000-0000-000000000000}",
                                unzipDirectory=str(folder), modelIdentifier=name, instanceName="bad")
    with pytest.raises(Exception, match="instantiate"):
        wrong.instantiate()


def test_fmpy_validation(unpacked: tuple[str, Path]) -> None:
    name, _ = unpacked
    assert validate_fmu(str(FMUS[name])) == []
