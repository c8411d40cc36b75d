"""The study's second model (issue 19): the same sweep and Hopf curves on another FMU with the
same parameters (the 10-normal-mode gear beside the study's gear, or one model with a
setting changed), in out/second/, and the two stability boundaries set side by side.

Each curve of the first model is matched to the nearest curve of the second (mean distance
of its points to the other's polyline, in units of the ranges). Along the matched pair, at
every point of the first curve, the second curve's crossings of that point's level of the
sweep parameter are interpolated (`harness.study_boundary.crossings`) and the nearest one in
the primary parameter is the difference there; levels the second curve does not reach are
left out. The largest of these is the largest difference in V along the curve — the
flexible model's convergence, in the paper's terms. Each turning point in the sweep
parameter (TP, the nose) is matched to the second's nearest, and their difference given.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from .fmi.embedded import embedded_fmus
from .hopf_region import Box, curve_lines
from .study_boundary import crossings

COMPARE_SCHEMA = "fmubif.boundary_compare/1"
COMPARE_FILE = "boundary_compare.json"
SECOND_FOLDER = "second"  # out/second/: the second model's sweep and Hopf curves


def second_fmu(model: str) -> Path:
    """The FMU of `model`: an embedded model's name, else a path to an .fmu or its folder."""
    embedded = embedded_fmus()
    if model in embedded:
        return embedded[model]
    path = Path(model).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"second model {model!r}: neither an embedded model "
                                f"({', '.join(embedded)}) nor an existing FMU path")
    return path


def _polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each of `points` to the polyline `line` (both already scaled)."""
    if len(line) == 1:
        return np.linalg.norm(points - line[0], axis=1)
    a, b = line[:-1], line[1:]
    d = b - a
    t = np.clip(np.einsum("pij,ij->pi", points[:, None, :] - a, d)
                / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0, 1)
    nearest = a + t[..., None] * d
    return np.min(np.linalg.norm(nearest - points[:, None, :], axis=2), axis=1)


def _difference(first: np.ndarray, second: np.ndarray, span: np.ndarray) -> dict[str, Any]:
    """The largest |V_first - V_second| at a common level, over the first curve's points."""
    best: Optional[tuple[float, np.ndarray, float]] = None
    compared = []
    for p, level in first:
        found = [v for v, _ in crossings(second, level, span)]
        if not found:
            continue
        other = min(found, key=lambda v: abs(v - p))
        compared.append(level)
        if best is None or abs(p - other) > abs(best[0]):
            best = (p - other, np.array([p, level]), other)
    if best is None:
        return {"compared": 0}
    diff, at, other = best
    return {"compared": len(compared), "levels": [min(compared), max(compared)],
            "largest": abs(diff), "relative": abs(diff) / abs(at[0]) if at[0] else None,
            "at": [float(at[0]), float(at[1])], "second_value": other}


def _noses(curves: Sequence[Mapping[str, Any]], parameter: str,
           across: str) -> list[tuple[int, np.ndarray]]:
    """Every turning point in `across` (TP) of the curves: (curve number, (V, across))."""
    return [(k, np.array([pt["params"][parameter], pt["params"][across]]))
            for k, c in enumerate(curves, 1) for pt in c["points"] if pt.get("label") == "TP"]


def compare_boundaries(first: Sequence[Mapping[str, Any]], second: Sequence[Mapping[str, Any]],
                       parameter: str, across: str, box: Box,
                       labels: tuple[str, str]) -> dict[str, Any]:
    """boundary_compare.json: for each curve of `first` (fmubif.curve/1 documents) its
    nearest curve of `second` and their largest difference in `parameter` at common levels
    of `across`; each nose of `first` beside the nearest of `second`."""
    span = np.array([hi - lo for lo, hi in box])
    lines_a, lines_b = curve_lines(first, parameter, across), curve_lines(second, parameter, across)
    pairs = []
    for k, line in enumerate(lines_a, 1):
        if not lines_b:
            pairs.append({"first": k, "second": None})
            continue
        means = [float(np.mean(_polyline_distance(line / span, b / span))) for b in lines_b]
        j = int(np.argmin(means))
        pairs.append({"first": k, "second": j + 1, "distance": means[j],
                      **_difference(line, lines_b[j], span)})
    noses_b = _noses(second, parameter, across)
    noses = []
    for k, tp in _noses(first, parameter, across):
        if not noses_b:
            noses.append({"first": k, "first_at": tp.tolist(), "second": None})
            continue
        j, other = min(noses_b, key=lambda n: float(np.linalg.norm((n[1] - tp) / span)))
        noses.append({"first": k, "first_at": tp.tolist(), "second": j,
                      "second_at": other.tolist(), "difference": (other - tp).tolist()})
    largest = [p["largest"] for p in pairs if "largest" in p]
    return {"schema": COMPARE_SCHEMA, "parameter": parameter, "across": across,
            "labels": list(labels), "curves": pairs, "noses": noses,
            "largest": max(largest) if largest else None}


def _without_curves(first: bool, second: bool) -> str:
    """Which model has no curve, as a sentence's start ("" when both have some)."""
    return {(True, True): "", (True, False): "The second model has no Hopf curve",
            (False, True): "The first model has no Hopf curve",
            (False, False): "Neither model has a Hopf curve"}[(first, second)]


def _difference_table(pairs: Sequence[Mapping[str, Any]], parameter: str, across: str) -> list[str]:
    """The largest difference in `parameter` along each curve and its match, as a table."""
    lines = [f"Largest difference in {parameter} along each curve, at the levels of {across} "
             f"that both curves reach (near a nose the curves run almost along the level, so "
             f"there a small shift in {across} shows as a large one in {parameter}; the noses' "
             "own difference is given below the table):", "",
             f"| curve | second's curve | {across} compared | largest difference in "
             f"{parameter} | relative | at ({parameter}, {across}) |", "|---|---|---|---|---|---|"]
    for p in pairs:
        if p["second"] is None:
            lines.append(f"| {p['first']} | none | - | - | - | - |")
        elif not p.get("compared"):
            lines.append(f"| {p['first']} | {p['second']} | none in common | - | - | - |")
        else:
            rel = "-" if p["relative"] is None else f"{p['relative']:.3%}"
            lines.append(f"| {p['first']} | {p['second']} | {p['levels'][0]:.6g} to "
                         f"{p['levels'][1]:.6g} | {p['largest']:.4g} | {rel} | "
                         f"{p['at'][0]:.6g}, {p['at'][1]:.6g} |")
    return lines + [""]


def compare_section(doc: Optional[Mapping[str, Any]], second: Mapping[str, Any]) -> list[str]:
    """report.md's two boundaries side by side. `second`: what the second model's phase
    found (its FMU, sweep size, curves and failures)."""
    if doc is None:
        return []
    parameter, across = doc["parameter"], doc["across"]
    first_label, second_label = doc["labels"]
    lines = [f"## Second model: {second_label}", "",
             f"FMU: `{second['fmu']}`; the same plan and box, its sweep of "
             f"{second['branches']} branches and {second['curves']} Hopf curve(s) in "
             f"`{SECOND_FOLDER}/`, both boundaries in one figure ({first_label}: black, "
             f"{second_label}: blue, dashed).", "", "![boundaries](boundary_compare.png)", ""]
    missing = _without_curves(bool(doc["curves"]), bool(second["curves"]))
    if missing:
        lines += [f"{missing}, so the boundaries cannot be set side by side (the notes "
                  f"below; the branches in `sweep.json` and `{SECOND_FOLDER}/sweep.json`).", ""]
    if doc["curves"]:
        lines += _difference_table(doc["curves"], parameter, across)
    if doc["largest"] is not None:
        lines += [f"**Largest difference in {parameter} between the boundaries: "
                  f"{doc['largest']:.4g}.**", ""]
    for n in doc["noses"]:
        at = f"({parameter}, {across}) = ({n['first_at'][0]:.6g}, {n['first_at'][1]:.6g})"
        if n["second"] is None:
            lines.append(f"- nose (TP) of curve {n['first']} at {at}: the second model's "
                         "curves have none")
        else:
            dv, da = n["difference"]
            lines.append(f"- nose (TP) of curve {n['first']} at {at}, of the second's curve "
                         f"{n['second']} at ({n['second_at'][0]:.6g}, {n['second_at'][1]:.6g}): "
                         f"{across} differs by {da:+.4g}, {parameter} by {dv:+.4g}")
    if not doc["noses"]:
        lines.append(f"- no nose (TP in {across}) on the first model's curves within the box")
    lines += [f"- second model: {note}" for note in second["notes"]]
    return lines + [""]
