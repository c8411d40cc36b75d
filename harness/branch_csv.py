"""Branches as CSV, so results of other tools can be set beside fmubif's.

One row per point: the parameter, the chosen states, stability, label. fmubif writes

    # fmubif.branch/1 as CSV
    # fixed: k=2000, c=7
    V,psi,psi_dot,Fy,stable,label
    1.0,0.0,0.0,0.0,1,EP

(floats as Python's shortest round-trip repr, stable 1/0, label empty where none) and reads
any CSV with a header row: the parameter is the first column unless named, the stability
column is called `stable` or `stability` (1/0, true/false, s/u, any case), the label column
`label` is optional, every other column is a state. Lines starting with '#' are comments;
a `# fixed: NAME=VALUE, ...` comment gives the fixed parameters.

CSV carries no eigenvalues, frequencies or Lyapunov coefficients: the points read back have
empty eigenvalue arrays, and the labelled HB/LP/BP rows become special points with the
parameter and state only. A CSV without a label column says nothing of special points;
such a branch has `diagnostics["labels"] = False`.
"""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from continuation import Branch, BranchPoint, SpecialPoint
from continuation.branch import LABELS

from .errors import FmuError, closest_names
from .results import write_text_atomic

MARKER = "# fmubif.branch/1 as CSV"
_FIXED = "# fixed:"
_STABILITY = {"1": True, "true": True, "s": True, "0": False, "false": False, "u": False}
_SPECIAL = ("HB", "LP", "BP")


class BranchFileError(FmuError):
    """A branch file (CSV or branch.json) that cannot be read; the message names the file."""


def branch_csv_text(branch: Branch, states: Optional[Sequence[str]] = None) -> str:
    """The CSV of `branch` with the states `states` (default: all, in order)."""
    chosen = list(branch.state_names if states is None else states)
    for name in chosen:
        if name not in branch.state_names:
            hint = closest_names(name, branch.state_names)
            raise ValueError(f"no state {name!r} in the branch"
                             + (f"; did you mean {', '.join(map(repr, hint))}?" if hint else ""))
    columns = [branch.state_names.index(n) for n in chosen]
    out = io.StringIO()
    out.write(MARKER + "\n")
    if branch.fixed:
        fixed = ", ".join(f"{k}={float(v)!r}" for k, v in branch.fixed.items())
        out.write(f"{_FIXED} {fixed}\n")
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([branch.parameter, *chosen, "stable", "label"])
    for pt in branch.points:
        writer.writerow([repr(float(pt.p)), *(repr(float(pt.x[i])) for i in columns),
                         int(bool(pt.stable)), pt.label or ""])
    return out.getvalue()


def write_branch_csv(branch: Branch, path: Path, states: Optional[Sequence[str]] = None,
                     overwrite: bool = False) -> Path:
    """Write the CSV of `branch` to `path` atomically (never over a finished file unless asked)."""
    return write_text_atomic(path, branch_csv_text(branch, states), overwrite)


def read_branch_csv(path: Path | str, parameter: Optional[str] = None) -> Branch:
    """A branch from a CSV file (the format in this module's docstring)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise BranchFileError(path, "no such branch file") from None
    fixed: dict[str, float] = {}
    rows = []
    for number, line in enumerate(lines, start=1):
        if line.startswith(_FIXED):
            fixed.update(_fixed(path, number, line[len(_FIXED):]))
        elif line.strip() and not line.startswith("#"):
            rows.append((number, line))
    if not rows:
        raise BranchFileError(path, "no header row (and no points)")
    parsed = list(csv.reader(line for _, line in rows))
    header = [h.strip() for h in parsed[0]]
    folded = [h.lower() for h in header]
    stab = [i for i, h in enumerate(folded) if h in ("stable", "stability")]
    if len(stab) != 1:
        raise BranchFileError(path, f"line {rows[0][0]}: the header {header} needs exactly one "
                              "stability column named 'stable' or 'stability'")
    label_col = folded.index("label") if "label" in folded else None
    if parameter is None:
        p_col = 0
    elif parameter in header:
        p_col = header.index(parameter)
    else:
        hint = closest_names(parameter, header)
        raise BranchFileError(path, f"no parameter column {parameter!r} in the header {header}"
                              + (f"; did you mean {hint[0]!r}?" if hint else ""))
    if p_col in (stab[0], label_col):
        raise BranchFileError(path, f"line {rows[0][0]}: the parameter column {header[p_col]!r} "
                              "is the stability or label column; name the parameter column first")
    state_cols = [i for i in range(len(header)) if i not in (p_col, stab[0], label_col)]
    points = []
    for (number, _), cells in zip(rows[1:], parsed[1:]):
        if len(cells) != len(header):
            raise BranchFileError(path, f"line {number}: {len(cells)} values for the "
                                  f"{len(header)} columns of the header")
        p, *x = (_number(path, number, header[i], cells[i]) for i in [p_col, *state_cols])
        label = (cells[label_col].strip() or None) if label_col is not None else None
        if label is not None and label not in LABELS:
            raise BranchFileError(path, f"line {number}: unknown label {label!r}; known: "
                                  f"{', '.join(LABELS)} (or empty)")
        points.append(BranchPoint(p=p, x=np.array(x), eigenvalues=np.zeros(0, dtype=complex),
                                  stable=_stable(path, number, header[stab[0]], cells[stab[0]]),
                                  label=label))
    special = [SpecialPoint(label=pt.label, p=pt.p, x=pt.x.copy(), index=i)
               for i, pt in enumerate(points) if pt.label in _SPECIAL]
    return Branch(parameter=header[p_col], fixed=fixed, state_names=[header[i] for i in state_cols],
                  points=points, special=special, message=f"read from {path}",
                  diagnostics={"source": str(path), "labels": label_col is not None})


def read_branch(path: Path | str) -> Branch:
    """A branch from a .csv file or a fmubif.branch/1 JSON document (any other suffix)."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return read_branch_csv(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
        branch = Branch.from_dict(document)
    except FileNotFoundError:
        raise BranchFileError(path, "no such branch file") from None
    except (ValueError, KeyError, TypeError) as exc:  # json.JSONDecodeError is a ValueError
        raise BranchFileError(path, f"not a readable fmubif.branch/1 document: {exc}") from None
    branch.diagnostics.setdefault("source", str(path))
    return branch


def _number(path: Path, line: int, column: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise BranchFileError(path, f"line {line}: column {column!r}: {text.strip()!r} is not a "
                              "number") from None


def _stable(path: Path, line: int, column: str, text: str) -> bool:
    try:
        return _STABILITY[text.strip().lower()]
    except KeyError:
        raise BranchFileError(path, f"line {line}: column {column!r}: {text.strip()!r} is not a "
                              "stability (1/0, true/false, s/u)") from None


def _fixed(path: Path, line: int, text: str) -> dict[str, float]:
    values = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, sep, value = item.partition("=")
        if not sep:
            raise BranchFileError(path, f"line {line}: expected NAME=VALUE in the fixed "
                                  f"parameters, got {item!r}")
        values[name.strip()] = _number(path, line, name.strip(), value)
    return values
