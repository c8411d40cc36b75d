"""Memory checks of the derivative and directional-derivative evaluation, through one tiny C
driver (tests/fixtures/memcheck/jacobian_driver.c) that calls an FMU binary at random states and,
every so many calls, builds the whole Jacobian of the derivatives and continuous outputs w.r.t.
the states and inputs, one fmi2GetDirectionalDerivative a column, as an importer does.

- valgrind memcheck (invalid access, uninitialised reads, leaks) on the normal binaries:
  TrailingWheel 10,000 calls, each with its Jacobian (30,000 directional derivatives); NoseGear
  1,000 calls and as many directional derivatives (about a minute: ~35 ms a call and ~1.5 s a
  Jacobian under valgrind; FMUBIF_MEMCHECK_GEAR_CALLS=10000 runs 10,000 under valgrind too,
  about 10 minutes).
- AddressSanitizer + UndefinedBehaviorSanitizer (invalid access, leaks, undefined behaviour; not
  uninitialised reads) on NoseGear.fmu built with them (fmu_src's sanitized_gear target, found
  in FMUBIF_SANITIZED_FMUS, which `make test` sets, so CI runs it): 10,000 derivative calls and
  10,200 directional derivatives (150 Jacobians of 68 columns) in about a minute (~4.4 ms a call,
  ~100 ms a Jacobian, the 67 other columns of each from the FMU's cache; fmu_src/CMakeLists.txt
  says which checks are left out for that). The driver is built with the sanitizers too, so that
  their runtime is loaded before the FMU's binary.

Faulty.fmu with an injected one-past-the-end read, built normally and with the sanitizers,
shows that each check can fail."""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path
from typing import Mapping, Sequence

import fmpy
import numpy as np
import pytest
from fixtures.faulty_fmu import faulty_fmu

from harness.fmi import archive
from harness.fmi.embedded import embedded_fmu
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem
from harness.settle import settle

ROOT = Path(__file__).resolve().parents[1]
DRIVER = Path(__file__).parent / "fixtures" / "memcheck" / "jacobian_driver.c"
CACHE = Path(__file__).parent / ".cache"
CALLS = 10_000
# The flexible gear costs ~1 ms a call natively and ~35 ms under memcheck: CI runs 1,000 calls
# under valgrind (about a minute with the directional derivatives) and the 10,000 under
# the sanitizers (below); FMUBIF_MEMCHECK_GEAR_CALLS=10000 runs 10,000 under valgrind too (about
# 10 minutes).
GEAR_CALLS = int(os.environ.get("FMUBIF_MEMCHECK_GEAR_CALLS", "1000"))
GEAR_V, GEAR_FZ = 10.0, 20e3
VALGRIND = shutil.which("valgrind")
needs_valgrind = pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed "
                                    "(Debian: apt-get install valgrind); memcheck not run")
MEMCHECK = (VALGRIND, "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect",
            "--show-leak-kinds=definite,indirect")
# The flags of fmu_src's sanitized_gear build; every error ends the run.
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize=alignment,null", "-fno-sanitize-address-use-after-scope",
            "-fno-omit-frame-pointer", "-fno-sanitize-recover=all"]
SANITIZER_EXIT = 98  # neither the driver's 0-2 nor valgrind's 99
SANITIZER_ENV = {
    "ASAN_OPTIONS": f"detect_leaks=1:abort_on_error=0:exitcode={SANITIZER_EXIT}",
    "UBSAN_OPTIONS": f"print_stacktrace=1:halt_on_error=1:exitcode={SANITIZER_EXIT}",
}
SANITIZER_ERRORS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:")


def compile_driver(exe: Path, *flags: str) -> Path:
    subprocess.run(["gcc", "-O1", "-g", "-Wall", "-Werror", *flags,
                    f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-o", str(exe), str(DRIVER), "-ldl", "-lm"],
                   check=True)
    return exe


@pytest.fixture(scope="module")
def driver(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return compile_driver(tmp_path_factory.mktemp("memcheck") / "jacobian_driver")


@pytest.fixture(scope="module")
def sanitized_driver(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return compile_driver(tmp_path_factory.mktemp("sanitized") / "jacobian_driver", *SANITIZE)


def listed(values: Sequence) -> str:
    return ",".join(map(str, values)) or "-"


def memcheck(driver: Path, fmu: Path, folder: Path, calls: int, center: Sequence[float],
             spread: Sequence[float], *settings: str, tool: Sequence[str] = MEMCHECK,
             env: Mapping[str, str] | None = None, jacobian_every: int = 1) -> subprocess.CompletedProcess:
    """`calls` derivative calls at states uniform in center +- spread, under `tool` (nothing for a
    sanitized driver) with `env` added to the environment; every `jacobian_every`-th also builds
    the Jacobian of the derivatives and continuous outputs w.r.t. the states and continuous
    inputs (one directional derivative per known) if the FMU provides directional derivatives."""
    md = archive.check_fmu(fmu)
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    binary = folder / "binaries" / "linux64" / f"{md.modelExchange.modelIdentifier}.so"
    knowns, unknowns = jacobian_references(md)
    every = jacobian_every if md.modelExchange.providesDirectionalDerivative else 0
    args = [listed(repr(float(v)) for v in center), listed(repr(float(v)) for v in spread),
            listed(u.variable.derivative.valueReference for u in md.derivatives),
            listed(u.variable.valueReference for u in md.derivatives),
            str(every), listed(knowns if every else []), listed(unknowns if every else [])]
    return subprocess.run([*tool, str(driver), str(binary), md.modelExchange.modelIdentifier,
                           md.guid, str(calls), *args, *settings],
                          capture_output=True, text=True, timeout=600, env={**os.environ, **(env or {})})


def jacobian_references(md) -> tuple[list[int], list[int]]:
    """The knowns (states, continuous inputs) and unknowns (derivatives, continuous outputs) of
    fmi2GetDirectionalDerivative in Continuous-Time Mode, as value references."""
    continuous = [v for v in md.modelVariables if v.variability == "continuous"]
    knowns = [u.variable.derivative.valueReference for u in md.derivatives]
    knowns += [v.valueReference for v in continuous if v.causality == "input"]
    unknowns = [u.variable.valueReference for u in md.derivatives]
    unknowns += [v.valueReference for v in continuous if v.causality == "output"]
    return knowns, unknowns


def nominals(fmu: Path) -> np.ndarray:
    md = archive.check_fmu(fmu)
    return np.array([float(u.variable.derivative.nominal or 1.0) for u in md.derivatives])


def sanitizer_errors(stderr: str) -> list[str]:
    return [e for e in SANITIZER_ERRORS if e in stderr]


@needs_valgrind
def test_trailing_wheel_derivatives_are_clean_under_memcheck(driver, tmp_path):
    fmu = embedded_fmu("TrailingWheel")
    scale = nominals(fmu)
    run = memcheck(driver, fmu, tmp_path, CALLS, 0 * scale, 3 * scale)
    assert run.returncode == 0, run.stderr[-3000:]
    assert f"{CALLS} calls OK" in run.stdout  # every call returned fmi2OK with finite values
    assert directional_calls(run.stdout) == 3 * CALLS  # a Jacobian (of der and Mz) at every call
    assert "ERROR SUMMARY: 0 errors" in run.stderr
    assert "definitely lost: 0 bytes" in run.stderr or "no leaks are possible" in run.stderr


def overread(driver: Path, fmu: Path, folder: Path, tool: Sequence[str] = MEMCHECK,
             env: Mapping[str, str] | None = None) -> subprocess.CompletedProcess:
    """20 calls of Faulty.fmu reading one value past its array from the 3rd evaluation on."""
    md = archive.check_fmu(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    scale = nominals(fmu)
    return memcheck(driver, fmu, folder, 20, 0 * scale, 3 * scale, f"{vr['fault']}=7", f"{vr['fault_at']}=3",
                    tool=tool, env=env)


@needs_valgrind
def test_memcheck_catches_a_read_past_the_end(driver, tmp_path):
    run = overread(driver, faulty_fmu(CACHE), tmp_path)
    assert run.returncode == 99, run.stderr[-3000:]  # valgrind's error exit code, not the driver's
    assert "Invalid read of size 8" in run.stderr


def test_sanitizers_catch_a_read_past_the_end(sanitized_driver, tmp_path):
    run = overread(sanitized_driver, faulty_fmu(CACHE, SANITIZE), tmp_path, tool=(), env=SANITIZER_ENV)
    assert run.returncode == SANITIZER_EXIT, run.stderr[-3000:]  # the sanitizer's exit code, not the driver's
    assert "ERROR: AddressSanitizer: heap-buffer-overflow" in run.stderr, run.stderr[-3000:]
    assert "READ of size 8" in run.stderr


@pytest.fixture(scope="module")
def gear_center() -> np.ndarray:
    """The settled gear at GEAR_V, GEAR_FZ, from the normal embedded NoseGear.fmu."""
    with FmuModel(embedded_fmu("NoseGear")) as model:
        system = FmuSystem(model, ["V", "Fz"])
        return settle(system, np.array([GEAR_V, GEAR_FZ])).x


def gear_derivatives(driver: Path, fmu: Path, folder: Path, calls: int, center: np.ndarray,
                     tool: Sequence[str] = MEMCHECK, env: Mapping[str, str] | None = None
                     ) -> subprocess.CompletedProcess:
    """`calls` states around the settled gear at GEAR_V, GEAR_FZ, each state within a tenth of
    its nominal (a valid configuration: the tire loaded, the Newton warm-started from the
    previous call's configuration as in a continuation run), and as many directional
    derivatives: the whole Jacobian (68 columns for NoseGear, one set of tangent passes, ~20
    calls' cost, the other columns from the FMU's cache) at every so many calls."""
    md = archive.check_fmu(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    columns = len(jacobian_references(md)[0])
    return memcheck(driver, fmu, folder, calls, center, 0.1 * nominals(fmu),
                    f"{vr['V']}={GEAR_V!r}", f"{vr['Fz']}={GEAR_FZ!r}", tool=tool, env=env,
                    jacobian_every=calls // math.ceil(calls / columns))


def directional_calls(stdout: str) -> int:
    found = re.search(r"(\d+) directional derivatives OK", stdout)
    return int(found.group(1)) if found else 0


@needs_valgrind
def test_nose_gear_derivatives_are_clean_under_memcheck(driver, gear_center, tmp_path):
    run = gear_derivatives(driver, embedded_fmu("NoseGear"), tmp_path, GEAR_CALLS, gear_center)
    assert run.returncode == 0, run.stderr[-3000:]
    assert f"{GEAR_CALLS} calls OK" in run.stdout
    assert directional_calls(run.stdout) >= GEAR_CALLS
    assert "ERROR SUMMARY: 0 errors" in run.stderr
    assert "definitely lost: 0 bytes" in run.stderr or "no leaks are possible" in run.stderr


@pytest.fixture
def sanitized_gear() -> Path:
    """Where NoseGear.fmu built with the sanitizers should be: in FMUBIF_SANITIZED_FMUS (absolute,
    or relative to the repository root)."""
    folder = os.environ.get("FMUBIF_SANITIZED_FMUS")
    if not folder:
        pytest.skip("FMUBIF_SANITIZED_FMUS is not set; `make test` builds the sanitized NoseGear.fmu "
                    "(fmu_src, FMUBIF_SANITIZED_GEAR) and runs this test on it")
    return ROOT / folder / "NoseGear.fmu"


# sanitized_gear first, so that a skip comes before the settle
def test_nose_gear_derivatives_are_clean_under_sanitizers(sanitized_gear, sanitized_driver, gear_center, tmp_path):
    if not sanitized_gear.is_file():  # configured but not built: a failure, never a silent skip
        pytest.fail(f"FMUBIF_SANITIZED_FMUS is set, but {sanitized_gear} does not exist: build fmu_src "
                    "with FMUBIF_BUILD_TESTS and FMUBIF_SANITIZED_GEAR on (its sanitized_gear target)")
    # The same variable table, hence the same model as the one that gave the center.
    assert archive.check_fmu(sanitized_gear).guid == archive.check_fmu(embedded_fmu("NoseGear")).guid
    run = gear_derivatives(sanitized_driver, sanitized_gear, tmp_path, CALLS, gear_center, tool=(), env=SANITIZER_ENV)
    assert run.returncode == 0, run.stderr[-3000:]
    assert f"{CALLS} calls OK" in run.stdout
    assert directional_calls(run.stdout) >= CALLS
    assert not sanitizer_errors(run.stderr), run.stderr[-3000:]
