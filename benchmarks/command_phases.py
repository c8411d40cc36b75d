"""`python -m benchmarks.command_phases T0 ARGS...`: `fmubif ARGS...` with the time of each of
its phases, printed as JSON on stderr's last line: seconds from T0 (the parent's
time.monotonic() just before it started this process; the clock is shared by processes).

For benchmarks/command.py only: it wraps the functions that begin and end each phase, so it
knows where they are; the command itself runs unchanged.
"""
from __future__ import annotations

import json
import sys
import time

T0 = float(sys.argv[1])
STAMPS: dict[str, float] = {"interpreter": time.monotonic() - T0}

from harness import analysis, figure_process  # noqa: E402
from harness.cli import branch_commands, program  # noqa: E402
from harness.fmi import fmu, isolation  # noqa: E402

STAMPS["imports"] = time.monotonic() - T0


def _stamped(owner, name: str, begin: str, end: str) -> None:
    """Record `begin` when owner.name is first called, `end` when a call of it last returned."""
    function = getattr(owner, name)

    def wrapper(*args, **kwargs):
        STAMPS.setdefault(begin, time.monotonic() - T0)
        try:
            return function(*args, **kwargs)
        finally:
            STAMPS[end] = time.monotonic() - T0

    setattr(owner, name, wrapper)


# the labels in the order of the phases; a begin label is recorded once, an end label last
_stamped(branch_commands, "start_worker_early", "command begins", "helpers started")
_stamped(isolation.IsolatedFmuSystem, "_start", "FMU open begins", "FMU open")  # isolated
_stamped(fmu.FmuModel, "__init__", "FMU open begins", "FMU open")  # in process
_stamped(analysis, "settle", "settle begins", "settled")
_stamped(analysis, "measure_noise", "noise begins", "continuation begins")
_stamped(branch_commands, "run_branch", "branch begins", "continued")
_stamped(figure_process.FigureProcess, "draw", "documents written", "figure drawn")

if __name__ == "__main__":
    code = 1
    try:
        code = program.main(sys.argv[2:])
    finally:
        STAMPS["exit"] = time.monotonic() - T0
        print(json.dumps({"code": code, "stamps": STAMPS}), file=sys.stderr)
