"""Two-parameter Hopf curves from a sweep (`fmubif sweep --hopf-curves`): every Hopf point
the sweep found is continued as a curve in (primary parameter, sweep parameter), unless a
curve computed before already passes through it.

The arclength measures the parameters in units of their ranges and the frequency in units
of the start point's: the gear's speed (m/s) and load (N) differ by four orders of
magnitude, and its frequency moves by tens of rad/s along a curve, so an arclength in raw
units would step in the load or the frequency alone (hundreds of points short of the nose).
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from continuation import HopfCurve, HopfCurveOptions, Steps, continue_hopf
from continuation.curve import TURNING_POINT

from .analysis import BranchRequest, SweepRun
from .fmi.isolation import open_system
from .results import save_figure, write_json_atomic


@dataclass(frozen=True)
class CurveRequest:
    """Bounds of the two parameters; a Hopf point within `covered` (in units of the ranges) of
    an earlier curve is not continued again; steps in units of the ranges (and omega in
    units of the start point's)."""

    bounds: tuple[tuple[float, float], tuple[float, float]]
    covered: float = 1e-3
    ds: float = 0.02
    ds_max: float = 0.05
    max_points: int = 400


def _at(pt: Any) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in pt.params.items())


def _joined(backward: HopfCurve, forward: HopfCurve) -> HopfCurve:
    """One curve from the two halves continued away from the same start point; its message
    names its ends and its turning points in the second parameter (the nose)."""
    start = np.array(list(forward.points[0].params.values()))
    # a half that left the box at once ended on its start point: keep that point once
    points = [pt for pt in reversed(backward.points[1:] if backward.points else [])
              if not np.allclose(list(pt.params.values()), start, rtol=1e-9, atol=0)] + forward.points
    ok = backward.success and forward.success
    curve = HopfCurve(forward.parameters, forward.fixed, forward.state_names, points, ok, "",
                      {"halves": [backward.diagnostics, forward.diagnostics]})
    first, last = points[0], points[-1]
    message = f"from {first.label or 'end'} at {_at(first)} to {last.label or 'end'} at {_at(last)}"
    for pt, kind in curve.turning_points():
        message += f"; {TURNING_POINT} ({kind} {curve.parameters[1]}) at {_at(pt)}"
    if not ok:
        message += "; " + "; ".join(h.message for h in (backward, forward) if not h.success)
    curve.message = message
    return curve


def _distance(curve: HopfCurve, p: np.ndarray, names: Sequence[str], span: np.ndarray) -> float:
    """Smallest distance, in units of the ranges, from p to the polyline of the curve."""
    pts = np.column_stack([curve.param(n) for n in names]) / span
    q = p / span
    if len(pts) == 1:
        return float(np.linalg.norm(pts[0] - q))
    a, b = pts[:-1], pts[1:]
    t = np.clip(np.einsum("ij,ij->i", q - a, b - a) / np.maximum(np.einsum("ij,ij->i", b - a, b - a), 1e-300), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * (b - a) - q, axis=1)))


def _options(names: tuple[str, str], curves: CurveRequest, direction: int, steps: Steps,
             omega: float) -> HopfCurveOptions:
    """Steps in units of the ranges, and of the start point's frequency for omega."""
    (lo1, hi1), (lo2, hi2) = curves.bounds
    return HopfCurveOptions(parameters=names, p_min=(lo1, lo2), p_max=(hi1, hi2),
                            direction=direction, steps=steps, scales=(hi1 - lo1, hi2 - lo2),
                            omega_scale=abs(omega))


def _halves(request: BranchRequest, names: tuple[str, str], values: dict[str, float],
            hopf: Any, curves: CurveRequest, jobs: int) -> list[HopfCurve]:
    """The two halves of the curve through `hopf`, continued away from it in opposite
    directions; with two jobs at once, each on an FMU instance of its own in a thread (an
    FMI call releases the GIL, and the FMU's Jacobians are most of a curve's cost)."""
    x, p = np.asarray(hopf.x), np.array([values[n] for n in names])
    with ExitStack() as stack:
        systems = [stack.enter_context(open_system(request.fmu, list(names), values,
                                                   isolate=request.isolate,
                                                   options=request.isolation))
                   for _ in range(2 if jobs > 1 else 1)]
        # the eigenvector rows are of the size of |J|: hold them to round-off of that
        scale = float(np.linalg.norm(systems[0].jac_x(x, p), np.inf))
        steps = Steps(ds=curves.ds, ds_max=curves.ds_max, max_points=curves.max_points,
                      residual_tol=max(Steps.residual_tol, 1e-12 * scale))

        def half(system: Any, direction: int) -> HopfCurve:
            return continue_hopf(system, x, p, float(hopf.omega),
                                 _options(names, curves, direction, steps, hopf.omega))

        if len(systems) == 1:
            return [half(systems[0], direction) for direction in (-1, 1)]
        with ThreadPoolExecutor(2, thread_name_prefix="hopf-curve") as pool:
            return list(pool.map(half, systems, (-1, 1)))


def hopf_curves(request: BranchRequest, sweep: SweepRun, curves: CurveRequest,
                jobs: int = 1) -> tuple[list[HopfCurve], list[dict[str, Any]]]:
    """A Hopf curve through every Hopf point of the sweep not yet on a curve, and the Hopf
    points from which no curve could be started (with the corrector's message). With
    `jobs` > 1 the two halves of each curve are continued at the same time."""
    names = (sweep.parameter, sweep.across)
    span = np.array([hi - lo for lo, hi in curves.bounds])
    found: list[HopfCurve] = []
    failed: list[dict[str, Any]] = []
    for run in sweep.runs:
        level = run.branch.fixed[sweep.across]
        for hopf in run.branch.special_of("HB"):
            p = np.array([hopf.p, level])
            if any(_distance(c, p, names, span) < curves.covered for c in found):
                continue
            values = {**request.values, sweep.across: level, sweep.parameter: hopf.p}
            halves = _halves(request, names, values, hopf, curves, jobs)
            if not any(h.points for h in halves):
                failed.append({sweep.parameter: hopf.p, sweep.across: level,
                               "error": "; ".join(h.message for h in halves)})
                continue
            backward, forward = halves if halves[1].points else halves[::-1]
            curve = _joined(backward, forward)
            curve.fixed = {k: v for k, v in request.values.items() if k not in names}
            found.append(curve)
    return found, failed


def curve_figure(sweep_doc: dict, curves: Sequence[HopfCurve]) -> Any:
    """The true two-parameter Hopf curves over the sweep's Hopf points (quasi-2-parameter)."""
    from .plots import boundary_figure

    fig = boundary_figure(sweep_doc)
    ax = fig.axes[0]
    for k, curve in enumerate(curves):
        ax.plot(curve.param(sweep_doc["parameter"]), curve.param(sweep_doc["across"]),
                color="tab:blue", linewidth=1.2, label="Hopf curves" if k == 0 else None)
        for pt in curve.points:
            if pt.label in ("GH", "BT", "ZH", "HH", TURNING_POINT):
                ax.annotate(pt.label, (pt.params[sweep_doc["parameter"]], pt.params[sweep_doc["across"]]),
                            fontsize=8, color="tab:blue")
    if curves:
        ax.legend(loc="best")
    return fig


def write_hopf_curves(curves: Sequence[HopfCurve], sweep_doc: dict, out: Path,
                      overwrite: bool = False) -> list[Path]:
    written = [write_json_atomic(out / f"hopf_curve_{k + 1}.json", c.to_dict(), overwrite)
               for k, c in enumerate(curves)]
    return written + save_figure(curve_figure(sweep_doc, curves), out / "hopf_curves.png", overwrite)
