"""harness: any FMI 2.0 Model Exchange FMU as a dynamical system f(x, p) for `continuation`,
and the analyses of the study on it. Three rooms:

    harness.fmi   opens, checks, isolates and calls an FMU (imports only harness.errors)
    harness       the analyses: settle, continue, sweep, verify, cycles, study, compare, and
                  their result files and figures
    harness.cli   the `fmubif` command line (only `python -m harness` imports it)

    from harness import FmuModel, FmuSystem, settle
    with FmuModel("MyGear.fmu", start_values={"Fz": 20000.0}) as model:
        system = FmuSystem(model, parameters=["V"])      # x' = f(x, [V])
        eq = settle(system, [10.0])                      # Newton, else simulation + Newton
"""
from __future__ import annotations

import importlib
from typing import Any

# Each public name and the module that defines it, imported on first use: a command that
# needs none of them (fmubif --help, info) does not pay for scipy's integrators.
_WHERE = {"FmuModel": "fmi.fmu", "IsolatedFmuSystem": "fmi.isolation",
          "IsolationOptions": "fmi.isolation", "open_system": "fmi.isolation",
          "FmuSystem": "fmi.system", "JacobianOptions": "fmi.system",
          "SettleOptions": "settle", "SettleResult": "settle", "settle": "settle",
          "ClassifyOptions": "timedomain", "classify": "timedomain", "simulate": "timedomain"}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'harness' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
