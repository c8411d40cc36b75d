"""Bifurcation diagram of a Branch (stable solid, unstable dashed, labelled points), curves
of Hopf and fold points in two parameters, and the amplitude of a family of periodic orbits."""
from __future__ import annotations

from typing import TYPE_CHECKING, Optional

import numpy as np

from .branch import Branch

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from .curve import Curve, FoldCurve, HopfCurve
    from .cycle import CycleBranch

_MARKERS = {"HB": ("s", "tab:red"), "LP": ("^", "tab:green"), "BP": ("D", "tab:purple"),
            "EP": ("o", "k"), "UZ": ("o", "0.4"), "MX": ("x", "tab:orange"),
            "GH": ("*", "tab:brown"), "ZH": ("P", "tab:cyan"), "HH": ("X", "tab:pink"),
            "BT": ("v", "tab:olive"), "CP": ("<", "tab:gray"), "TP": (">", "tab:blue")}
_CYCLE_MARKERS = {"HB": ("s", "tab:red"), "LPC": ("^", "tab:green"), "PD": ("D", "tab:purple"),
                  "NS": ("*", "tab:brown"), "EP": ("o", "k"), "UZ": ("o", "0.4"),
                  "MX": ("x", "tab:orange")}


def branch_values(branch: Branch, y: str | int = "norm") -> tuple[np.ndarray, str]:
    """The plotted quantity at every point and its axis label: "norm" (2-norm of x),
    a state name, or a state index."""
    X = branch.x
    if isinstance(y, str) and y == "norm":
        return np.linalg.norm(X, axis=1), "|x|"
    if isinstance(y, str):
        if y not in branch.state_names:
            raise ValueError(f"unknown state {y!r}; states are {branch.state_names}")
        i = branch.state_names.index(y)
    else:
        i = int(y)
    return X[:, i], branch.state_names[i]


def draw_styled(ax: "Axes", p: np.ndarray, values: np.ndarray, stable: np.ndarray,
                labels: list, color: str, markers: Optional[dict] = None) -> None:
    """A family of points against its parameter: a segment is solid when both its ends are
    stable, dashed otherwise; labelled points marked (markers: label -> (marker, colour))."""
    markers = _MARKERS if markers is None else markers
    solid = stable[:-1] & stable[1:]  # style of the segment from point k to k + 1
    start = 0
    for k in range(1, solid.size + 1):
        if k == solid.size or solid[k] != solid[start]:  # a run of equal style ends
            ax.plot(p[start:k + 1], values[start:k + 1], color=color,
                    linestyle="-" if solid[start] else "--", linewidth=1.5)
            start = k
    for q, v, label in zip(p, values, labels):
        if label in markers:
            marker, c = markers[label]
            ax.plot([q], [v], marker=marker, color=c, linestyle="none")
            ax.annotate(label, (q, v), textcoords="offset points", xytext=(4, 4),
                        fontsize=8, color=c)


def plot_branch(branch: Branch, y: str | int = "norm", ax: Optional["Axes"] = None,
                color: str = "tab:blue", scale: float = 1.0, ylabel: Optional[str] = None,
                xlabel: Optional[str] = None) -> "Axes":
    """Draw the branch on `ax` (a new figure's axes if None) and return the axes.

    A segment between two points is solid when both are stable, dashed otherwise; special
    points are stable when only their critical eigenvalues are on the axis, so the style
    changes exactly at them. The plotted values are multiplied by `scale` (radians to
    degrees, say); the axis labels default to the names."""
    if ax is None:
        from matplotlib.figure import Figure  # no pyplot: safe without a display
        ax = Figure().add_subplot()
    values, name = branch_values(branch, y)
    values = scale * values
    draw_styled(ax, branch.p, values, branch.stable, [pt.label for pt in branch.points], color)
    scale = max(1.0, float(np.max(np.abs(values)))) if values.size else 1.0
    if values.size and np.ptp(values) < 1e-9 * scale:  # a flat branch: no axis of rounding noise
        mid = float(np.mean(values))
        ax.set_ylim(mid - 0.05 * scale, mid + 0.05 * scale)
    ax.set_xlabel(xlabel or branch.parameter)
    ax.set_ylabel(ylabel or name)
    return ax


def plot_hopf_curve(curve: "HopfCurve", x: Optional[str] = None, y: Optional[str] = None,
                    ax: Optional["Axes"] = None, color: str = "tab:red") -> "Axes":
    """Draw a Hopf curve in the plane of its two parameters (x: the first by default):
    solid where the Hopf bifurcation is supercritical (l1 < 0), dashed where subcritical,
    dotted where l1 is unknown; GH and end points marked and labelled."""
    if ax is None:
        from matplotlib.figure import Figure
        ax = Figure().add_subplot()
    x = x or curve.parameters[0]
    y = y or curve.parameters[1]
    px, py = curve.param(x), curve.param(y)
    kind = [":" if pt.first_lyapunov is None else ("-" if pt.first_lyapunov < 0 else "--")
            for pt in curve.points]
    # segment k joins points k and k+1; one that starts on a GH point (l1 = 0, of either
    # sign) takes the kind of its end
    seg = [kind[k + 1] if curve.points[k].label == "GH" else kind[k] for k in range(len(px) - 1)]
    start = 0
    for k in range(1, len(seg) + 1):
        if k == len(seg) or seg[k] != seg[start]:
            ax.plot(px[start:k + 1], py[start:k + 1], color=color, linestyle=seg[start],
                    linewidth=1.5)
            start = k
    _mark_curve_points(ax, curve, x, y)
    return ax


def plot_fold_curve(curve: "FoldCurve", x: Optional[str] = None, y: Optional[str] = None,
                    ax: Optional["Axes"] = None, color: str = "tab:green") -> "Axes":
    """Draw a fold curve in the plane of its two parameters (x: the first by default),
    solid, with its CP, BT, ZH and end points marked and labelled; on the axes of a Hopf
    curve (ax) it shows where the two meet."""
    if ax is None:
        from matplotlib.figure import Figure
        ax = Figure().add_subplot()
    x = x or curve.parameters[0]
    y = y or curve.parameters[1]
    ax.plot(curve.param(x), curve.param(y), color=color, linestyle="-", linewidth=1.5)
    _mark_curve_points(ax, curve, x, y)
    return ax


def _mark_curve_points(ax: "Axes", curve: "Curve", x: str, y: str) -> None:
    for pt in curve.points:
        if pt.label in _MARKERS:
            marker, c = _MARKERS[pt.label]
            ax.plot([pt.params[x]], [pt.params[y]], marker=marker, color=c, linestyle="none")
            ax.annotate(pt.label, (pt.params[x], pt.params[y]), textcoords="offset points",
                        xytext=(4, 4), fontsize=8, color=c)
    ax.set_xlabel(x)
    ax.set_ylabel(y)


def plot_cycle_amplitude(cycle_branch: "CycleBranch", state: str | int,
                         ax: Optional["Axes"] = None, color: str = "tab:blue",
                         scale: float = 1.0) -> "Axes":
    """Amplitude of `state` (name or index) against the parameter on `ax` (a new figure's
    axes if None), times `scale` (a unit conversion): stable orbits solid, unstable dashed,
    special points labelled."""
    if ax is None:
        from matplotlib.figure import Figure  # no pyplot: safe without a display
        ax = Figure().add_subplot()
    names = cycle_branch.state_names
    if isinstance(state, str):
        if state not in names:
            raise ValueError(f"unknown state {state!r}; states are {names}")
        i = names.index(state)
    else:
        i = int(state)
    draw_styled(ax, cycle_branch.p, scale * cycle_branch.amplitude[:, i], cycle_branch.stable,
                [pt.label for pt in cycle_branch.points], color, _CYCLE_MARKERS)
    ax.set_xlabel(cycle_branch.parameter)
    ax.set_ylabel(f"amplitude of {names[i]}")
    return ax
