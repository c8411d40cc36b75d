"""Which FMUs the benchmarks measure.

The folder named by FMUBIF_BENCHMARK_FMUS (`python -m benchmarks --fmus DIR`), e.g. a build of
one's own that should not replace the shared harness/fmus/ copy, where it has the FMU; else the
embedded FMUs of the imported harness. Run from the project root, `python -m benchmarks`
imports the source tree's harness, whose harness/fmus/ a fresh clone lacks (the FMUs are built
into the installed package and the CMake build folder): then those of the installed package,
or else of the build folder, are measured, and the run says so once.

The 80-state BrusselatorChain.fmu is a test fixture, built (and cached) by the tests' builder.
"""
from __future__ import annotations

import functools
import importlib.metadata
import os
import sys
from pathlib import Path
from typing import Optional

from harness.fmi.embedded import FMU_DIR, embedded_fmu, embedded_fmus
from tests.fixtures.brusselator_chain import brusselator_chain_fmu

ENV = "FMUBIF_BENCHMARK_FMUS"
ROOT = Path(__file__).resolve().parents[1]


def benchmark_fmu(name: str) -> Path:
    folder = os.environ.get(ENV)
    if folder and (Path(folder) / f"{name}.fmu").exists():
        return Path(folder) / f"{name}.fmu"
    if name in embedded_fmus():
        return embedded_fmus()[name]
    for other in (_installed_fmus(), ROOT / "build" / "wheel" / "fmus"):
        if other is not None and (other / f"{name}.fmu").exists():
            _say_once(other)
            return other / f"{name}.fmu"
    return embedded_fmu(name)  # the harness's own error: where it looked, what to do


def chain_fmu() -> Path:
    return brusselator_chain_fmu(ROOT / "tests" / ".cache")


def _installed_fmus() -> Optional[Path]:
    """harness/fmus/ of the installed fmubif package, if there is one."""
    try:
        return Path(importlib.metadata.distribution("fmubif").locate_file("harness/fmus"))
    except importlib.metadata.PackageNotFoundError:
        return None


@functools.cache
def _say_once(folder: Path) -> None:
    print(f"benchmarks: the imported harness has no FMUs in {FMU_DIR}; measuring those in {folder}",
          file=sys.stderr)


def oscillator_fmu() -> Path:
    """The 2-state Oscillator.fmu test fixture (isolated by default: a vendor's generationTool)."""
    from tests.fixtures.fixture_fmus import build_fixture

    return build_fixture("Oscillator", ROOT / "tests" / "fixtures" / "oscillator", ROOT / "tests" / ".cache")
