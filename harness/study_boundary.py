"""The study's time-domain runs beside its Hopf curves (issue 19): runs that test the boundary
itself, not only the regular grid.

At a few levels of the sweep parameter spread over the curves' range, every crossing of a
Hopf curve with the level (the primary parameter there, V_c, interpolated along the curve)
gets two runs, at V_c (1 - margin) and V_c (1 + margin); a crossing at the primary
parameter's zero (|V_c| below 1 % of its range: a damping crossing 0, say), where that would
put both runs on the curve itself, gets them at V_c -+ margin times the range instead. Each
is expected on its side of the curve: unstable inside the region the curves enclose
(`harness.hopf_region`), stable outside.
A crossing is left out, and said why, where the curve runs nearly along the level (at the
nose it is tangent, and a small step in V does not cross it), where a run would leave the
box, or where both runs fall on one side (another curve within the margin).

The runs are the grid's (`harness.verify`), each written to out/boundary/runs/ as it
finishes and read back on resume; boundary_runs.json holds them with their expected verdicts.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from continuation.events import bracketed_root

from .hopf_region import curve_lines, sweep_box, unstable_at
from .parallel import Parallel
from .verify import NEAR_ZERO, RunSpec, VerifyOptions, offset_scale, run_points

BOUNDARY_SCHEMA = "fmubif.boundary_runs/1"
BOUNDARY_FILE = "boundary_runs.json"
FOLDER = "boundary"  # out/boundary/runs/<point>.json
# A crossing counts as transversal when the curve's direction, in units of the ranges, makes
# at least this sine with the level (about 6 degrees).
MIN_SINE = 0.1
KEEP = ("verdict", "growth_rate", "seconds", "interface", "window", "window_reason", "message")


@dataclass
class BoundaryRuns:
    """boundary_runs.json's document, and the runs' calls and counts for the cost table."""

    doc: dict[str, Any]
    calls: list[dict[str, int]] = field(default_factory=list)
    computed: int = 0
    resumed: int = 0


def crossings(line: np.ndarray, level: float, span: np.ndarray) -> list[tuple[float, float]]:
    """Where the polyline `line` ((m, 2): primary parameter, level parameter) crosses `level`:
    the primary parameter there and the sine of the crossing angle (in units of the ranges).
    Interpolated by cubics through the four points around the crossing, in chord length: the
    points lie on the curve to its corrector's tolerance, and a straight line between points
    0.05 of the ranges apart would be off by their curvature times the spacing squared."""
    q = line / span
    a = line[:, 1] - level
    found = []
    for i in range(len(line)):
        if a[i] == 0:  # a point on the level (a curve's end on the box's edge, say)
            j = min(i, len(line) - 2)
            found.append((float(line[i, 0]), _sine(q[j:j + 2]) if len(line) > 1 else 0.0))
        elif i + 1 < len(line) and a[i] * a[i + 1] < 0:
            found.append((_interpolated(line, q, a, i), _sine(q[i:i + 2])))
    return found


def _sine(segment: np.ndarray) -> float:
    """Sine of the angle between a segment (scaled) and a level of the second parameter."""
    step = segment[1] - segment[0]
    return float(abs(step[1]) / np.linalg.norm(step))


def _interpolated(line: np.ndarray, q: np.ndarray, a: np.ndarray, i: int) -> float:
    """The primary parameter where a (the level parameter minus the level) is zero between
    points i and i + 1, by cubics in chord length through the points i - 1 to i + 2."""
    near = np.arange(max(i - 1, 0), min(i + 3, len(line)))
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q[near], axis=0), axis=1))])
    degree = len(near) - 1
    fit_a, fit_p = np.polyfit(t, a[near], degree), np.polyfit(t, line[near, 0], degree)
    k = int(np.searchsorted(near, i))
    # the tolerances scipy's brentq used here (its defaults)
    root = bracketed_root(lambda s: np.polyval(fit_a, s), t[k], t[k + 1], 2e-12, maxiter=100)
    return float(np.polyval(fit_p, root))


def boundary_levels(lines: Sequence[np.ndarray], count: int) -> list[float]:
    """`count` levels spread evenly inside the curves' range of the level parameter (not its
    ends: a curve's extreme is where it turns, tangent to the level), rounded to a thousandth
    of that range's decade for readable tables."""
    values = np.concatenate([line[:, 1] for line in lines]) if lines else np.empty(0)
    if not count or not len(values) or np.ptp(values) == 0:
        return []
    lo, hi = float(values.min()), float(values.max())
    step = 10.0 ** np.floor(np.log10(hi - lo) - 3)
    return [float(np.round(v / step) * step) for v in np.linspace(lo, hi, count + 2)[1:-1]]


def place_runs(sweep: Mapping[str, Any], curves: Sequence[Mapping[str, Any]], count: int,
               margin: float) -> tuple[list[dict[str, Any]], list[str]]:
    """The runs beside the curves' crossings of `count` levels (curve, level, crossing,
    offset, the run's point, its expected verdict) and why any crossing has none."""
    parameter, across = sweep["parameter"], sweep["across"]
    box = sweep_box(sweep)
    span = np.array([hi - lo for lo, hi in box])
    lines = curve_lines(curves, parameter, across)
    planned, skipped = [], []
    for level in boundary_levels(lines, count):
        for k, line in enumerate(lines, 1):
            for value, sine in crossings(line, level, span):
                at = f"curve {k} at {across} = {level:g}, {parameter} = {value:.6g}"
                scale = offset_scale(value, span[0])
                runs = [(offset, value + offset * scale) for offset in (-margin, margin)]
                if sine < MIN_SINE:
                    skipped.append(f"{at}: the curve runs nearly along the level (sine {sine:.2g})")
                elif any(not box[0][0] <= p <= box[0][1] for _, p in runs):
                    skipped.append(f"{at}: a run {margin:.0%} from it leaves the box")
                else:
                    planned += [{"curve": k, across: level, "crossing": value, "offset": offset,
                                 "scale": scale, parameter: p} for offset, p in runs]
    if not planned:
        return [], skipped
    inside = unstable_at(sweep, curves, np.array([[r[parameter], r[across]] for r in planned]))
    if inside is None:
        return [], skipped + ["the curves cut no region of the box, so neither side of them "
                              "is known to be unstable"]
    for run, unstable in zip(planned, inside):
        run["expected"] = "u" if unstable else "s"
    kept = []
    for pair in zip(planned[::2], planned[1::2]):
        if pair[0]["expected"] == pair[1]["expected"]:
            skipped.append(f"curve {pair[0]['curve']} at {across} = {pair[0][across]:g}, "
                           f"{parameter} = {pair[0]['crossing']:.6g}: both runs on one side "
                           f"(another curve within {margin:.0%})")
        else:
            kept += pair
    return kept, skipped


def run_boundary(sweep: Mapping[str, Any], curves: Sequence[Mapping[str, Any]], count: int,
                 margin: float, fmu: Path, values: Mapping[str, float], options: VerifyOptions,
                 out: Path, parallel: Parallel = Parallel(), resume: bool = False,
                 overwrite: bool = False, progress: bool = False) -> BoundaryRuns:
    """The runs `place_runs` places, on the time-domain machinery of the grid; each finished
    run in out/boundary/runs/ (read back with `resume`), a failed one recorded with its error."""
    parameter, across = sweep["parameter"], sweep["across"]
    planned, skipped = place_runs(sweep, curves, count, margin)
    specs = [RunSpec(fmu, {parameter: r[parameter], across: r[across]}, dict(values), options)
             for r in planned]
    records, resumed = run_points(specs, progress, out / FOLDER, overwrite, parallel, resume)
    runs, failed = [], []
    for plan, record in zip(planned, records):
        if "error" in record:
            failed.append({**plan, "error": record["error"]})
        else:
            runs.append({**plan, **{k: record[k] for k in KEEP if k in record},
                         "agrees": record["verdict"] == plan["expected"]})
    doc = {"schema": BOUNDARY_SCHEMA, "parameter": parameter, "across": across, "margin": margin,
           "levels": boundary_levels(curve_lines(curves, parameter, across), count),
           "runs": runs, "failed": failed, "skipped": skipped}
    return BoundaryRuns(doc, [r["calls"] for r in records if "calls" in r],
                        len(records) - len(resumed), len(resumed))


def _side(run: Mapping[str, Any], parameter: str) -> str:
    """Where a run sits from its crossing, for the report ("+2% of V = 6.02")."""
    crossing = f"{parameter} = {run['crossing']:.6g}"
    if run.get("scale", run["crossing"]) == run["crossing"]:
        return f"{run['offset']:+.0%} of {crossing}"
    return f"{run['offset']:+.0%} of the {parameter} range from {crossing}"


def boundary_section(doc: Optional[Mapping[str, Any]]) -> list[str]:
    """report.md's runs beside the curves: one row per run, and how many agree."""
    if doc is None:
        return []
    parameter, across, margin = doc["parameter"], doc["across"], doc["margin"]
    runs = doc["runs"]
    levels = ", ".join(f"{v:g}" for v in doc["levels"]) or "none"
    lines = [f"## Runs beside the Hopf curves: {len(runs)} at {margin:.0%} either side", "",
             f"At {across} = {levels}, every crossing of a Hopf curve gets a run {margin:.0%} "
             f"below and one {margin:.0%} above its {parameter} (of the {parameter} range at a "
             f"crossing within {NEAR_ZERO:.0%} of it from zero); each is expected unstable (u) "
             "inside the region the curves enclose and stable (s) outside (the boundary "
             "figure marks them with diamonds).", ""]
    if runs:
        lines += [f"| {across} | {parameter} | side of the curve | expected | verdict | "
                  "growth rate (1/s) | agrees |", "|---|---|---|---|---|---|---|"]
        for r in runs:
            rate = "-" if r.get("growth_rate") is None else f"{r['growth_rate']:.4g}"
            lines.append(f"| {r[across]:.6g} | {r[parameter]:.6g} | {_side(r, parameter)} "
                         f"on curve {r['curve']} | "
                         f"{r['expected']} | {r['verdict']} | {rate} | "
                         f"{'yes' if r['agrees'] else 'no'} |")
        lines.append("")
    total = len(runs) + len(doc["failed"])
    lines.append(f"**{sum(r['agrees'] for r in runs)} of {total} boundary runs agree with the "
                 "curves.**")
    lines += [f"- no run at {across} = {f[across]:g}, {parameter} = {f[parameter]:.6g}: "
              f"{f['error']}" for f in doc["failed"]]
    lines += [f"- left out: {note}" for note in doc["skipped"]]
    return lines + [""]
