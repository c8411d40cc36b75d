"""harness.fmi: everything that opens, checks, isolates and calls an FMU.

    archive     the .fmu file: safe extraction, the model description checked against FMI 2.0
    fmu         FmuModel: one instance, its variables, start values, log and call counters
    bindings    how a parameter, input or state of the FMU is set during continuation
    system      FmuSystem: the FMU as x' = f(x, p) with Jacobians (directional or finite
                differences), the System protocol of `continuation`
    fastcall    compiled loops of FMI calls (fmu_src/fastcall), used by FmuSystem when present
    isolation   the same system with the FMU in a worker process (`worker`), so that a crash or
                a hang of the FMU ends that process only
    embedded    the FMUs built from fmu_src/ and installed with the package

This room imports nothing of `harness` but `harness.errors`: no analysis, no command line.
"""
from __future__ import annotations

import importlib
from typing import Any

# Each public name and the module that defines it, imported on first use: a worker process
# imports this package and should pay only for the modules it uses.
_WHERE = {"check_fmu": "archive", "FmuModel": "fmu", "FmuSystem": "system",
          "JacobianOptions": "system", "IsolatedFmuSystem": "isolation",
          "IsolationOptions": "isolation", "open_system": "isolation",
          "embedded_fmu": "embedded", "embedded_fmus": "embedded"}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'harness.fmi' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
