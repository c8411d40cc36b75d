"""The unstable region that Hopf curves enclose in a box of two parameters.

A Hopf curve that enters and leaves the box cuts it in two; which side is unstable follows
from the sweep: the midpoints of its branches' unstable intervals lie there. The region is
the intersection of the unstable sides of every such curve (the gear's lower boundary with
its nose, and the upper one coming back into the box), evaluated on a grid for shading.
A curve that ends inside the box (it failed, or ran out of points) cuts nothing and is left
out; without any cutting curve there is no region (None). `unstable_at` asks the same of any
points, from a study's sweep.json and hopf_curve_<k>.json documents (the runs placed either
side of the curves take their expected verdicts from it).
"""
from __future__ import annotations

from typing import Any, Mapping, Optional, Sequence

import numpy as np

Box = tuple[tuple[float, float], tuple[float, float]]
SPECIAL = ("HB", "LP", "BP")  # bifurcations a branch stores as points of their own
ON_EDGE = 1e-6  # an end this close to an edge (relative to the box) lies on it


def _perimeter(point: np.ndarray, box: Box) -> Optional[float]:
    """Where on the box's edge a point lies, counter-clockwise from (xlo, ylo): 0-1 bottom,
    1-2 right, 2-3 top, 3-4 left; None off the edge."""
    (xlo, xhi), (ylo, yhi) = box
    u = (point[0] - xlo) / (xhi - xlo)
    v = (point[1] - ylo) / (yhi - ylo)
    if abs(v) <= ON_EDGE:
        return float(np.clip(u, 0, 1))
    if abs(u - 1) <= ON_EDGE:
        return 1 + float(np.clip(v, 0, 1))
    if abs(v - 1) <= ON_EDGE:
        return 2 + float(np.clip(1 - u, 0, 1))
    if abs(u) <= ON_EDGE:
        return 3 + float(np.clip(1 - v, 0, 1))
    return None


def _corners_between(t_from: float, t_to: float, box: Box) -> list[tuple[float, float]]:
    """The box's corners passed walking counter-clockwise from t_from to t_to."""
    (xlo, xhi), (ylo, yhi) = box
    corners = {1: (xhi, ylo), 2: (xhi, yhi), 3: (xlo, yhi), 4: (xlo, ylo)}
    end = t_to if t_to >= t_from else t_to + 4
    return [corners[(k - 1) % 4 + 1] for k in range(int(np.floor(t_from)) + 1, int(np.ceil(end)))
            if t_from < k < end]


def _sides(curve: np.ndarray, box: Box) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """The two polygons a curve from edge to edge cuts the box into; None if it does not."""
    t_start, t_end = _perimeter(curve[0], box), _perimeter(curve[-1], box)
    if t_start is None or t_end is None:
        return None
    ccw = np.vstack([curve, _corners_between(t_end, t_start, box) or np.empty((0, 2))])
    cw = np.vstack([curve, _corners_between(t_start, t_end, box)[::-1] or np.empty((0, 2))])
    return ccw, cw


def unstable_mask(curves: Sequence[np.ndarray], box: Box, unstable: np.ndarray,
                  X: np.ndarray, Y: np.ndarray) -> Optional[np.ndarray]:
    """True at the grid points (X, Y) inside the unstable region: on the side of every cutting
    curve (an (m, 2) array of its points) where the points `unstable` (k, 2) lie."""
    from matplotlib.path import Path

    grid = np.column_stack([X.ravel(), Y.ravel()])
    mask = None
    for curve in curves:
        sides = _sides(np.asarray(curve, float), box)
        if sides is None or not len(unstable):
            continue
        inside = [Path(side).contains_points(unstable) for side in sides]
        counts = [int(np.count_nonzero(i)) for i in inside]
        if counts[0] == counts[1]:
            continue  # the sweep cannot tell the sides apart
        side = Path(sides[int(np.argmax(counts))]).contains_points(grid).reshape(X.shape)
        mask = side if mask is None else mask & side
    return mask


# ---- the region of a study's files (sweep.json, hopf_curve_<k>.json) ------------------------

def _unstable(point: Mapping[str, Any]) -> bool:
    """Whether a branch point is unstable: a neutral one (eigenvalues on the imaginary axis
    within their error bound, `stable` false) is not; a document from before points had a
    `stability` has only `stable`."""
    return point.get("stability", "stable" if point["stable"] else "unstable") == "unstable"


def unstable_intervals(branch: Mapping[str, Any]) -> list[tuple[float, float]]:
    """The parameter intervals where the branch is unstable (neutral points are not: an
    undamped chain has no unstable interval). An interval ends at the located bifurcation
    (HB, LP, BP: stored as a point of its own) or neutral point next to it, else half way
    to the next stable point."""
    points = branch["points"]
    p = [pt["p"] for pt in points]
    intervals, k = [], 0
    while k < len(points):
        if not _unstable(points[k]):
            k += 1
            continue
        j = k
        while j + 1 < len(points) and _unstable(points[j + 1]):
            j += 1

        def edge(inner: int, outer: int) -> float:
            if not 0 <= outer < len(points):
                return p[inner]
            # a neutral point next to unstable ones is where the pair crosses, to its bound
            on_edge = (points[outer]["label"] in SPECIAL
                       or points[outer].get("stability") == "neutral")
            return p[outer] if on_edge else 0.5 * (p[inner] + p[outer])

        lo, hi = sorted((edge(k, k - 1), edge(j, j + 1)))
        intervals.append((lo, hi))
        k = j + 1
    return intervals


def interval_edges(branch: Mapping[str, Any]) -> list[tuple[float, float, bool, bool]]:
    """`unstable_intervals` with, for each end, whether it is a bifurcation (True) or the
    end of the branch (False: the boundary lies beyond the computed range)."""
    p = [pt["p"] for pt in branch["points"]]
    ends = (min(p), max(p))
    return [(lo, hi, lo not in ends, hi not in ends) for lo, hi in unstable_intervals(branch)]


def sweep_box(sweep: Mapping[str, Any]) -> Box:
    """The box the sweep's branches span: the primary parameter's range, the sweep levels'."""
    across = sweep["across"]
    ps = [pt["p"] for b in sweep["branches"] for pt in b["points"]]
    levels = [float(b["fixed"][across]) for b in sweep["branches"]]
    return (float(min(ps)), float(max(ps))), (float(min(levels)), float(max(levels)))


def sweep_unstable(sweep: Mapping[str, Any]) -> np.ndarray:
    """(k, 2): the midpoint of every unstable interval of every branch, at its level."""
    across = sweep["across"]
    return np.array([(0.5 * (lo + hi), float(b["fixed"][across])) for b in sweep["branches"]
                     for lo, hi in unstable_intervals(b)]).reshape(-1, 2)


def curve_lines(curves: Sequence[Mapping[str, Any]], parameter: str,
                across: str) -> list[np.ndarray]:
    """Each fmubif.curve/1 document's points as an (m, 2) array of (parameter, across)."""
    return [np.array([[pt["params"][parameter], pt["params"][across]] for pt in c["points"]],
                     dtype=float).reshape(-1, 2) for c in curves]


def unstable_at(sweep: Mapping[str, Any], curves: Sequence[Mapping[str, Any]],
                points: np.ndarray) -> Optional[np.ndarray]:
    """True at each of `points` ((k, 2) in (parameter, across)) inside the unstable region
    the curves enclose in the sweep's box; None where they cut no region."""
    points = np.asarray(points, float).reshape(-1, 2)
    lines = curve_lines(curves, sweep["parameter"], sweep["across"])
    return unstable_mask(lines, sweep_box(sweep), sweep_unstable(sweep), points[:, 0], points[:, 1])
