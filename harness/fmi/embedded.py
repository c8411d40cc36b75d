"""The FMUs built from fmu_src/ and installed with the package."""

from __future__ import annotations

from pathlib import Path

FMU_DIR = Path(__file__).parents[1] / "fmus"  # harness/fmus, where CMake installs them
DEFAULT_MODEL = "NoseGear"


def embedded_fmus() -> dict[str, Path]:
    """Model identifier -> path of every FMU installed with fmubif."""
    return {p.stem: p for p in sorted(FMU_DIR.glob("*.fmu"))}


def embedded_fmu(name: str = DEFAULT_MODEL) -> Path:
    """Path of the embedded FMU `name`; a clear error when the package was installed without it."""
    fmus = embedded_fmus()
    if name not in fmus:
        have = ", ".join(fmus) or "none"
        raise FileNotFoundError(
            f"embedded FMU {name!r} not found in {FMU_DIR} (installed: {have}); "
            "reinstall fmubif so that CMake builds the FMUs from fmu_src/"
        )
    return fmus[name]
