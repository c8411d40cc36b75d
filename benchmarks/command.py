"""A small FMU's whole command against the bare imports it cannot do without: `fmubif -q
continue` on the 2-state Oscillator fixture (c from 0.5 to -0.5 through its Hopf point at c = 0),
isolated (the default for an FMU fmubif did not build) and in process, each with its figure and
without (`--figures none`, a scripted run's), and
`python -c "import numpy, scipy.linalg, fmpy"`, interleaved round by round in fresh
interpreters; the minimum of each is kept (the machine's other load only adds). The phases of
one more run of each command come from benchmarks/command_phases.py: seconds from the
interpreter's start to the end of each phase.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .models import ROOT, oscillator_fmu
from .table import Row

ROUNDS = 5
BARE = [sys.executable, "-c", "import numpy, scipy.linalg, fmpy"]
BRANCH = ["--param", "c", "--start", "0.5", "--stop", "-0.5"]
# the command's global options and its own, by mode
MODES = {"isolated (the default)": ([], []),
         "in process (--no-isolate)": ([], ["--no-isolate"]),
         "isolated, no figure (--figures none)": (["--figures", "none"], []),
         "in process, no figure (--figures none --no-isolate)": (["--figures", "none"],
                                                                 ["--no-isolate"])}
# (label of the phase, stamp at its end) in the order of the command
PHASES = (("interpreter", "interpreter"), ("imports", "imports"),
          ("checks", "FMU open begins"), ("FMU open", "FMU open"), ("settle", "settled"),
          ("continuation", "continued"), ("documents", "documents written"),
          ("figure wait", "figure drawn"), ("exit", "exit"))


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}


def _wall(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, env=_env(), cwd=ROOT, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def _command(fmu: Path, mode: tuple[list[str], list[str]], out: Path) -> list[str]:
    return ["-q", *mode[0], "continue", str(fmu), *BRANCH, *mode[1], "--out", str(out)]


def _phases(fmu: Path, mode: tuple[list[str], list[str]], out: Path) -> str:
    """'imports 0.41, checks 0.52, ...': when each phase ended, seconds from the start."""
    argv = [sys.executable, "-m", "benchmarks.command_phases", repr(time.monotonic()),
            *_command(fmu, mode, out)]
    done = subprocess.run(argv, check=True, env=_env(), cwd=ROOT, capture_output=True, text=True)
    stamps = json.loads(done.stderr.strip().splitlines()[-1])["stamps"]
    return ", ".join(f"{label} {stamps[key]:.2f}" for label, key in PHASES if key in stamps)


def run() -> list[Row]:
    fmu = oscillator_fmu()
    walls: dict[str, list[float]] = {"bare": [], **{name: [] for name in MODES}}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(ROUNDS):
            walls["bare"].append(_wall(BARE))
            for name, mode in MODES.items():
                out = Path(tmp) / f"{k}-{list(MODES).index(name)}"
                walls[name].append(_wall([sys.executable, "-m", "harness", *_command(fmu, mode, out)]))
        phases = {name: _phases(fmu, mode, Path(tmp) / f"phases-{i}")
                  for i, (name, mode) in enumerate(MODES.items())}
    bare = min(walls["bare"])
    rows = [Row("python -c 'import numpy, scipy.linalg, fmpy'", bare, "s",
                f"min of {ROUNDS}, interleaved with the commands below")]
    for name in MODES:
        wall = min(walls[name])
        rows += [Row(f"Oscillator (2 states) `fmubif continue`, whole command, {name}", wall, "s",
                     f"min of {ROUNDS}; phases of one more run, ended at (s): {phases[name]}"),
                 Row(f"Oscillator `fmubif continue`, {name} / bare import", wall / bare, "ratio",
                     "target <= 1.5")]
    return rows
