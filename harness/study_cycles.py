"""The study's limit cycles: the shimmy amplitude born at each Hopf point of the study's
branch (drawn above the equilibria in Fig. 6) and, on request, of every branch of the sweep
(the amplitude map over both parameters), with the report's table of them.

A vertical family (its parameter fixed while the amplitude grows: a linear centre at its
Hopf point) is tabulated as neutral and said to be so: each of its orbits has a second
Floquet multiplier at 1, so neither its stability nor its folds can be read.

Families go to out/cycles/cycles_<k>.json (the one-parameter branch) and, for the sweep,
out/cycles/<across>=<value>/cycles_<k>.json; each is written as its points are found and
resumed where it stopped (see `harness.cycles`).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Optional

import numpy as np

from continuation import Branch

from . import cycles
from .parallel import Parallel
from .plots import CYCLES_FOLDER, axis

if TYPE_CHECKING:
    from continuation import CycleBranch

CYCLES = ("none", "branch", "all")  # which branches' families a study continues
TABLE_ROWS = 6  # points of each family the report tabulates
# A family whose parameter moves less than this (times max(1, |p|)) is vertical: ten times
# the collocation corrector's tolerance on the parameter (CYCLE_STEPS.newton_tol, absolute
# in the parameter's own units), so within it the parameter did not move at all.
VERTICAL = 1e-9


@dataclass
class StudyCycles:
    """The families of the branch and of the sweep's branches (by level of `across`; a
    level without any is left out, so that an empty `sweep` means no amplitude map), and
    the Hopf points whose family could not be computed (level, k, error; level None: the
    study's branch)."""

    branch: dict[int, "CycleBranch"] = field(default_factory=dict)
    sweep: dict[float, dict[int, "CycleBranch"]] = field(default_factory=dict)
    failed: list[tuple[Optional[float], int, str]] = field(default_factory=list)
    shared: dict[int, int] = field(default_factory=dict)  # the branch's HB -> family ending there
    computed: int = 0

    @property
    def count(self) -> int:
        return len(self.families())

    def families(self) -> list["CycleBranch"]:
        return [*self.branch.values(), *(f for fams in self.sweep.values() for f in fams.values())]


def sweep_folder(out: Path, across: str, level: float) -> Path:
    return out / CYCLES_FOLDER / f"{across}={level:.9g}"


def _source(path: Path, doc: Mapping[str, Any], fmu: Path) -> cycles.BranchSource:
    return cycles.BranchSource(path, dict(doc), Branch.from_dict(dict(doc)), fmu)


def run_study_cycles(which: str, out: Path, fmu: Path, across: str,
                     options: cycles.FamilyOptions, parallel: Parallel, resume: bool,
                     progress: bool) -> StudyCycles:
    """The families `which` asks for ("branch" or "all"), from the branch and sweep files
    the earlier phases wrote in `out`; finished families of an earlier run are read back."""
    if which not in CYCLES:
        raise ValueError(f"cycles {which!r}: choose from {', '.join(CYCLES)}")
    result = StudyCycles()
    if which == "none":
        return result
    sources: list[tuple[Optional[float], cycles.BranchSource, Path]] = []
    doc = json.loads((out / "branch.json").read_text(encoding="utf-8"))
    sources.append((None, _source(out / "branch.json", doc, fmu), out / CYCLES_FOLDER))
    if which == "all":
        for path in sorted((out / "branches").glob("*.json")):
            doc = json.loads(path.read_text(encoding="utf-8"))
            level = float(doc["fixed"][across])
            sources.append((level, _source(path, doc, fmu), sweep_folder(out, across, level)))
    for level, source, folder in sources:
        run = cycles.run_in_order(source, range(1, len(source.hopf_points) + 1), folder,
                                  options, resume, parallel, progress)
        result.computed += run.computed
        if level is None:
            result.branch, result.shared = run.families, run.shared
        elif run.families:
            result.sweep[level] = run.families
        result.failed += [(level, k, error) for k, error in run.failed.items()]
    return result


def vertical_spread(family: "CycleBranch") -> Optional[float]:
    """How far the parameter moves over a vertical family (orbits of growing amplitude at
    one parameter value, as a linear centre has at its Hopf point, l1 = 0); None for a
    family that moves in its parameter, or is too short to tell."""
    p = family.p
    if len(p) < 3 or not np.any(family.amplitude[1:] > 0):
        return None
    spread = float(np.ptp(p))
    return spread if spread <= VERTICAL * max(1.0, float(np.max(np.abs(p)))) else None


def _vertical_note(k: int, family: "CycleBranch", spread: float, state: str, label: str,
                   scale: float) -> str:
    """Why a vertical family's stability and folds are not read."""
    i = family.state_names.index(state)
    folds = ("; its LPC points are noise, not folds" if family.special_of("LPC") else "")
    return (f"- HB {k}: a vertical family: {family.parameter} stays within {spread:.2g} of "
            f"{family.points[0].p:.6g} while the amplitude of {label} grows to "
            f"{float(np.max(family.amplitude[:, i])) * scale:.4g}: the Hopf point is "
            "degenerate (l1 = 0 and every higher coefficient too, as at a linear centre: "
            "orbits of every amplitude at one parameter value), each orbit has a second "
            "Floquet multiplier at 1 (the family's own "
            f"direction), so its stability is neutral, not read from the multipliers{folds}")


def cycles_table(families: Mapping[int, "CycleBranch"], state: str, units: Mapping[str, str],
                 shared: Mapping[int, int] = {}) -> str:
    """A Markdown table of each family at a few of its orbits: the parameter, the amplitude
    of `state` (half of max - min; degrees for radians), the frequency 1 / period and the
    stability (neutral for a vertical family); under it, how each family ended."""
    label, scale = axis(units, state)
    lines = []
    vertical = {k: vertical_spread(f) for k, f in families.items()}
    for k, family in sorted(families.items()):
        if state not in family.state_names or not family.points:
            continue
        if not lines:
            lines = [f"| HB | {family.parameter} | amplitude of {label} | f (Hz) | stable |",
                     "|---|---|---|---|---|"]
        i = family.state_names.index(state)
        rows = np.unique(np.linspace(0, len(family.points) - 1, TABLE_ROWS).round().astype(int))
        for r in rows:
            pt = family.points[r]
            stable = "neutral" if vertical[k] is not None else "yes" if pt.stable else "no"
            lines.append(f"| {k} | {pt.p:.4g} | {pt.amplitude[i] * scale:.4g} | "
                         f"{1.0 / pt.period:.4g} | {stable} |")
    ended = [f"- {cycles.describe(k, f)}" for k, f in sorted(families.items())]
    ended += [_vertical_note(k, families[k], spread, state, label, scale)
              for k, spread in sorted(vertical.items())
              if spread is not None and state in families[k].state_names]
    ended += [f"- HB {j}: the family of HB {k} ends there (the same orbits)"
              for j, k in sorted(shared.items())]
    return "\n".join(lines + [""] + ended) if lines else "\n".join(ended)
