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
from continuation.curve_continuation import FAILURES
from continuation.hopf_curve import correct_hopf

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


def _steps(system: Any, x: np.ndarray, p: np.ndarray, curves: CurveRequest,
           points: int) -> Steps:
    """The curve's steps, its residual held to round-off of |f_x| (the size of the
    eigenvector rows of the defining system)."""
    scale = float(np.linalg.norm(system.jac_x(x, p), np.inf))
    return Steps(ds=curves.ds, ds_max=curves.ds_max, max_points=points,
                 residual_tol=max(Steps.residual_tol, 1e-12 * scale))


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
        steps = _steps(systems[0], x, p, curves, curves.max_points)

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


def _crossings(curve: HopfCurve, names: Sequence[str], level: float) -> list[tuple[Any, Any, float]]:
    """The segments (a, b, fraction from a) where the curve passes the level of names[1]."""
    a2, pts = curve.param(names[1]) - level, curve.points
    if len(pts) < 2:
        return [(pts[0], pts[0], 0.0)] if len(pts) and a2[0] == 0.0 else []
    found = []
    for i in range(len(pts)):
        if a2[i] == 0.0:  # a point on the level (a curve's end on the box's edge, say)
            j = min(i, len(pts) - 2)
            found.append((pts[j], pts[j + 1], float(i - j)))
        elif i + 1 < len(pts) and a2[i] * a2[i + 1] < 0.0:
            found.append((pts[i], pts[i + 1], float(a2[i] / (a2[i] - a2[i + 1]))))
    return found


def on_curves(request: BranchRequest, sweep: SweepRun, curves: Sequence[HopfCurve],
              bounds: tuple[tuple[float, float], tuple[float, float]],
              jobs: int = 1) -> list[dict[str, Any]]:
    """How far each Hopf point of the sweep lies from the curves, in units of the range of the
    first parameter: the curve's own crossing of the point's level, interpolated between the
    two curve points around it and corrected on the Hopf defining system with the level fixed
    (the polyline alone sags by ~ds^2 between points), against the Hopf point that the branch
    located by Brent's method on its eigenvalues: two methods, one boundary. The nearest
    crossing counts; a point with none in reach gets distance None. The corrections share
    one FMU instance (two, in two threads, with `jobs` > 1)."""
    names = (sweep.parameter, sweep.across)
    span = bounds[0][1] - bounds[0][0]
    out, todo = [], []
    for run in sweep.runs:
        level = run.branch.fixed[sweep.across]
        for hopf in run.branch.special_of("HB"):
            found = [(abs(a.params[names[0]] + t * (b.params[names[0]] - a.params[names[0]])
                          - hopf.p), a, b, t)
                     for curve in curves for a, b, t in _crossings(curve, names, level)]
            row: dict[str, Any] = {names[0]: hopf.p, names[1]: level, "distance": None}
            if found:
                todo.append((row, hopf.p, level, *min(found, key=lambda f: f[0])[1:]))
            out.append(row)
    if not todo:
        return out
    values = {**request.values, names[0]: todo[0][1], names[1]: todo[0][2]}
    with ExitStack() as stack:
        systems = [stack.enter_context(open_system(request.fmu, list(names), values,
                                                   isolate=request.isolate,
                                                   options=request.isolation))
                   for _ in range(min(2 if jobs > 1 else 1, len(todo)))]

        def correct(system: Any, share: list[tuple]) -> None:
            for row, p, level, a, b, t in share:
                row.update(_corrected_crossing(system, names, level, a, b, t, bounds))
                if row.get("on_curve") is not None:
                    row["distance"] = abs(row["on_curve"] - p) / span

        with ThreadPoolExecutor(len(systems), thread_name_prefix="on-curves") as pool:
            list(pool.map(correct, systems, [todo[k::len(systems)] for k in range(len(systems))]))
    return out


def _corrected_crossing(system: Any, names: Sequence[str], level: float, a: Any, b: Any,
                        t: float, bounds: tuple[tuple[float, float], tuple[float, float]]
                        ) -> dict[str, Any]:
    """The Hopf point of the curve at the level, from the interpolation between a and b,
    corrected with the second parameter fixed (the eigenvector found again), as a curve's
    start is."""
    v = a.params[names[0]] + t * (b.params[names[0]] - a.params[names[0]])
    x = (1 - t) * a.x + t * b.x
    omega = (1 - t) * a.omega + t * b.omega
    p = np.array([v, level])
    curves = CurveRequest(bounds=bounds)
    options = _options(tuple(names), curves, 1, _steps(system, x, p, curves, 1), omega)
    try:
        _, corrected, _ = correct_hopf(system, x, p, omega, options)
    except FAILURES as exc:
        return {"on_curve": None, "error": f"no start point: {exc}"}
    return {"on_curve": float(corrected[0])}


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
