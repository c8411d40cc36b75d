"""Every figure of fmubif, drawn from the result documents alone (branch.json, sweep.json,
verify.json), so `fmubif plot DIR` redraws exactly what the commands drew.

- branch: the branch (stable solid, unstable dashed, labels) over the largest real part of
  the eigenvalues (the paper's Fig. 6);
- sweep: every branch of the sweep in (parameter, across), stable solid, unstable dashed,
  Hopf points marked (its Fig. 7a);
- boundary: the stability boundary through the Hopf points, the unstable region shaded, and
  the time-domain verdicts s/u/m on it (its Fig. 7b);
- verify: the verdicts alone, when there is no sweep to draw them on (on their grid of two
  parameters, or against their growth rates along one);
- compare: the two branches of `fmubif compare`, B in A's coordinates, over the largest real
  part of their eigenvalues.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence

import numpy as np

from continuation import Branch, plot_branch
from continuation.plot import branch_values, draw_styled

from .hopf_region import curve_lines, interval_edges, sweep_box, sweep_unstable, unstable_mask
from .results import save_figure
from .resume import MANIFEST

if TYPE_CHECKING:
    from continuation import CycleBranch

    from .compare import Comparison

Doc = Mapping[str, Any]
DEGREES_PER_RADIAN = 180.0 / np.pi
VERDICT_COLORS = {"s": "tab:green", "u": "tab:red", "m": "tab:orange"}
CYCLE_COLORS = ("tab:orange", "tab:green", "tab:purple", "tab:brown")
CYCLES_FOLDER = "cycles"  # a study's families of cycles (harness.study_cycles)


def _figure(size: tuple[float, float]) -> Any:
    from matplotlib.figure import Figure

    return Figure(figsize=size)


def unit_label(units: Mapping[str, str], name: str) -> str:
    """Variable `name` with the unit its model description declares (`units`: the result
    documents' "units"), for an axis whose values are drawn as stored."""
    return f"{name} ({units[name]})" if units.get(name) else name


def axis(units: Mapping[str, str], name: str) -> tuple[str, float]:
    """The axis label of variable `name` and the factor its values are drawn with: angles
    in degrees where the unit is rad."""
    if units.get(name) == "rad":
        return f"{name} (deg)", DEGREES_PER_RADIAN
    return unit_label(units, name), 1.0


def branch_figure(branch: Branch, y: str | int = "norm", units: Mapping[str, str] = {},
                  cycles: Sequence["CycleBranch"] = ()) -> Any:
    """Two panels: the branch (stable solid, unstable dashed, labels), with the limit cycles
    born on it drawn as the largest and smallest value of `y` along each orbit, and below
    it the largest real part of the eigenvalues, whose zero crossings are the bifurcations."""
    fig = _figure((7, 6))
    top, bottom = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    xlabel = unit_label(units, branch.parameter)
    ylabel, scale = axis(units, y) if isinstance(y, str) and y != "norm" else (None, 1.0)
    plot_branch(branch, y=y, ax=top, scale=scale, ylabel=ylabel)
    values, _ = branch_values(branch, y)
    drawn = [c for c in cycles if y in c.state_names]
    for i, family in enumerate(drawn):
        _draw_envelope(top, family, str(y), scale, CYCLE_COLORS[i % len(CYCLE_COLORS)])
    if drawn:
        top.set_autoscaley_on(True)
        top.relim()
        top.autoscale_view()  # plot_branch fixed the limits to the equilibria alone
        top.legend(handles=_cycle_legend(), loc="best", fontsize=8)
    elif np.max(np.abs(values), initial=0.0) < 1e-12:
        top.set_ylim(-1.0, 1.0)  # a branch at zero: show it at zero, not its round-off
    fixed = ", ".join(f"{k} = {v:g}" for k, v in branch.fixed.items())
    top.set_title(f"equilibria in {branch.parameter}" + (f"; {fixed}" if fixed else ""))
    top.set_xlabel("")
    leading = [max(pt.eigenvalues.real) if pt.eigenvalues.size else np.nan for pt in branch.points]
    bottom.plot(branch.p, leading, color="tab:blue")
    bottom.axhline(0.0, color="k", linewidth=0.8)
    bottom.set_xlabel(xlabel)
    bottom.set_ylabel("max Re(eigenvalue) (1/s)")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    return fig


def _draw_envelope(ax: Any, family: "CycleBranch", state: str, scale: float, color: str) -> None:
    """The extremes of `state` along the family's orbits (stable solid, unstable dashed)."""
    i = family.state_names.index(state)
    p = family.p
    stable = family.stable
    labels = [pt.label if pt.label not in (None, "HB") else None for pt in family.points]
    for extreme in ("maximum", "minimum"):
        values = np.array([getattr(pt, extreme)[i] for pt in family.points]) * scale
        draw_styled(ax, p, values, stable, labels, color)


def _cycle_legend() -> list[Any]:
    from matplotlib.lines import Line2D

    return [Line2D([], [], color="tab:blue", label="equilibria"),
            Line2D([], [], color=CYCLE_COLORS[0], label="limit cycles: max and min"),
            Line2D([], [], color="0.4", linestyle="--", label="unstable")]


def amplitude_map_figure(sweep: Doc, families: Mapping[float, Sequence["CycleBranch"]],
                         state: str, units: Mapping[str, str] = {}) -> Any:
    """The cycles' amplitude of `state` over (parameter, across): every orbit of every
    family at its parameter and level, coloured by amplitude (stable dots, unstable
    crosses), over the sweep's Hopf points. `units`: of the states (a branch's "units")."""
    parameter, across = sweep["parameter"], sweep["across"]
    label, scale = axis(units, state)
    ax = _figure((7, 4.5)).add_subplot()
    points = [(pt.p, level, pt.amplitude[f.state_names.index(state)] * scale, pt.stable)
              for level, fams in families.items() for f in fams if state in f.state_names
              for pt in f.points]
    if points:
        p, lv, amp, stable = (np.array(v) for v in zip(*points))
        stable = stable.astype(bool)
        norm = dict(vmin=0.0, vmax=float(np.max(amp)) or 1.0, cmap="viridis")
        shown = ax.scatter(p[stable], lv[stable], c=amp[stable], marker="o", s=18, **norm)
        ax.scatter(p[~stable], lv[~stable], c=amp[~stable], marker="x", s=18, **norm)
        ax.figure.colorbar(shown, ax=ax, label=f"amplitude of {label}")
    _mark_hopf(ax, sweep)
    if sweep["boundary"]:
        ax.legend(loc="upper right")  # not beside the axes, where the colour bar is
    _label_axes(ax, sweep, parameter, across)
    ax.set_title("limit-cycle amplitude: stable dots, unstable crosses")
    ax.grid(True, alpha=0.3)
    return ax.figure


def cycles_figure(branch: Branch, cycles: Mapping[int, "CycleBranch"], state: str,
                  units: Mapping[str, str] = {}) -> Any:
    """The classic bifurcation diagram: the amplitude of `state` against the parameter, the
    equilibria at zero (stable solid, unstable dashed, Hopf points marked), every family of
    cycles above them (stable solid, unstable dashed, special points labelled). `units`: the
    branch's (angles drawn in degrees)."""
    from continuation import plot_cycle_amplitude

    label, scale = axis(units, state)
    ax = _figure((7, 4.5)).add_subplot()
    draw_styled(ax, branch.p, np.zeros(len(branch.points)), branch.stable,
                [pt.label if pt.label == "HB" else None for pt in branch.points], "k")
    colors = ("tab:blue", *CYCLE_COLORS)
    for i, (k, family) in enumerate(sorted(cycles.items())):
        plot_cycle_amplitude(family, state, ax=ax, color=colors[i % len(colors)], scale=scale)
    fixed = ", ".join(f"{k} = {v:g}" for k, v in branch.fixed.items())
    ax.set_title(f"limit cycles in {branch.parameter}" + (f"; {fixed}" if fixed else ""))
    ax.set_xlabel(unit_label(units, branch.parameter))
    ax.set_ylabel(f"amplitude of {label}")
    ax.grid(True, alpha=0.3)
    return ax.figure


def _cycles_folder_figure(folder: Path) -> Optional[Any]:
    """cycles.png of a `fmubif cycles` folder (its manifest names the branch the families
    were born on), of the branch's plotted state where it is a state, else the first state;
    None for any other folder."""
    manifest = folder / MANIFEST
    if not manifest.exists():
        return None
    doc = json.loads(manifest.read_text(encoding="utf-8"))
    if doc.get("command") != "cycles":
        return None
    branch_file = Path(doc["settings"]["branch"])
    if not branch_file.exists():
        raise FileNotFoundError(f"{manifest}: the branch of these cycles, {branch_file}, is not "
                                "there to draw cycles.png over")
    record = json.loads(branch_file.read_text(encoding="utf-8"))
    branch = Branch.from_dict(record)
    state = record.get("plot_state")
    state = state if state in branch.state_names else branch.state_names[0]
    return cycles_figure(branch, dict(enumerate(read_families(folder))), state,
                         record.get("units") or {})


def _level(branch: Doc, across: str) -> float:
    return float(branch["fixed"][across])


def _branches(sweep: Doc) -> list[Doc]:
    return sorted(sweep["branches"], key=lambda b: _level(b, sweep["across"]))


def sweep_figure(sweep: Doc) -> Any:
    """Every branch of the sweep at its level of `across`: stable solid, unstable dashed."""
    parameter, across = sweep["parameter"], sweep["across"]
    ax = _figure((7, 4.5)).add_subplot()
    for branch in _branches(sweep):
        level = _level(branch, across)
        p = np.array([pt["p"] for pt in branch["points"]])
        stable = np.array([pt["stable"] for pt in branch["points"]])
        for lo, hi, unstable in _runs(stable):
            ax.plot(p[lo:hi + 1], np.full(hi + 1 - lo, level), color="k", linewidth=1.2,
                    linestyle="--" if unstable else "-")
    _mark_hopf(ax, sweep)
    _label_axes(ax, sweep, parameter, across)
    ax.set_title(f"{len(sweep['branches'])} branches in {parameter}: stable solid, unstable dashed")
    ax.grid(True, alpha=0.3)
    return ax.figure


def _runs(stable: np.ndarray) -> list[tuple[int, int, bool]]:
    """Point ranges [lo, hi] whose segments are all stable or all unstable, and which; a
    segment is unstable when either end is (located bifurcations count as stable)."""
    if len(stable) < 2:
        return []
    unstable = ~(stable[:-1] & stable[1:])
    cuts = [0] + [k for k in range(1, len(unstable)) if unstable[k] != unstable[k - 1]] + [len(unstable)]
    return [(a, b, bool(unstable[a])) for a, b in zip(cuts[:-1], cuts[1:])]


def _mark_hopf(ax: Any, sweep: Doc) -> None:
    boundary = sweep["boundary"]
    if boundary:
        ax.plot([b[sweep["parameter"]] for b in boundary], [b[sweep["across"]] for b in boundary],
                "ks", markersize=5, markerfacecolor="white", label="HB", zorder=3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))


def boundary_figure(sweep: Doc, verify: Optional[Doc] = None) -> Any:
    """The stability boundary in (parameter, across), the unstable region shaded.

    Between two neighbouring branches with as many unstable intervals each, the k-th
    intervals are joined by straight edges (the boundary lines through the Hopf points);
    a branch whose count differs from its neighbour's is shaded in a band half way to it."""
    parameter, across = sweep["parameter"], sweep["across"]
    ax = _figure((7, 4.5)).add_subplot()
    branches = _branches(sweep)
    levels = [_level(b, across) for b in branches]
    intervals = [interval_edges(b) for b in branches]
    shade = dict(color="tab:red", alpha=0.18, linewidth=0)
    for i in range(len(branches) - 1):
        a, b = intervals[i], intervals[i + 1]
        y0, y1 = levels[i], levels[i + 1]
        if len(a) == len(b):
            for (lo0, hi0, *bif0), (lo1, hi1, *bif1) in zip(a, b):
                ax.fill([lo0, hi0, hi1, lo1], [y0, y0, y1, y1], **shade)
                for e0, e1, k in ((lo0, lo1, 0), (hi0, hi1, 1)):
                    if bif0[k] and bif1[k]:  # a boundary line joins two Hopf points only
                        ax.plot([e0, e1], [y0, y1], color="k", linewidth=1.5)
        else:
            mid = 0.5 * (y0 + y1)
            for (lo, hi, *_), (ya, yb) in [(iv, (y0, mid)) for iv in a] + [(iv, (mid, y1)) for iv in b]:
                ax.fill([lo, hi, hi, lo], [ya, ya, yb, yb], **shade)
    for level, ivs in zip(levels, intervals):
        for lo, hi, *_ in ivs:
            ax.plot([lo, hi], [level, level], color="tab:red", linewidth=0.8, alpha=0.6)
    _mark_hopf(ax, sweep)
    if verify is not None:
        _mark_verdicts(ax, verify, parameter, across)
    xs = [pt["p"] for b in branches for pt in b["points"]]
    xs += [run[parameter] for run in verify["runs"]] if verify is not None else []
    if xs:
        pad = 0.03 * (max(xs) - min(xs) or 1.0)  # room for the verdict letters at the ends
        ax.set_xlim(min(xs) - pad, max(xs) + pad)
    _label_axes(ax, sweep, parameter, across)
    runs = f"; {len(verify['runs'])} time-domain runs: s stable, u unstable, m marginal" if verify else ""
    ax.set_title(f"stability boundary, unstable region shaded{runs}", fontsize=10)
    ax.grid(True, alpha=0.3)
    return ax.figure


def curve_boundary_figure(sweep: Doc, curves: Sequence[Doc], verify: Optional[Doc] = None,
                          boundary_runs: Optional[Doc] = None) -> Any:
    """The stability boundary from the two-parameter Hopf curves (fmubif.curve/1 documents):
    the region they enclose in the sweep's box shaded (`harness.hopf_region`), the curves
    with their labelled points (TP: the nose), the sweep's Hopf points and the verdicts; the
    runs beside the curves (boundary_runs.json) as diamonds coloured by verdict."""
    parameter, across = sweep["parameter"], sweep["across"]
    box = sweep_box(sweep)
    lines = curve_lines(curves, parameter, across)
    X, Y = np.meshgrid(np.linspace(*box[0], 400), np.linspace(*box[1], 400))
    mask = unstable_mask(lines, box, sweep_unstable(sweep), X, Y)
    ax = _figure((7, 4.5)).add_subplot()
    if mask is not None:
        ax.contourf(X, Y, mask.astype(float), levels=[0.5, 1.5], colors=["tab:red"], alpha=0.18)
    _draw_curves(ax, curves, lines, parameter, across, dict(color="k", linewidth=1.5), "Hopf curves")
    _mark_hopf(ax, sweep)
    if verify is not None:
        _mark_verdicts(ax, verify, parameter, across)
    if boundary_runs is not None and boundary_runs["runs"]:
        _mark_boundary_runs(ax, boundary_runs, parameter, across)
    _box_limits(ax, box)
    _label_axes(ax, sweep, parameter, across)
    runs = f"; {len(verify['runs'])} time-domain runs: s stable, u unstable, m marginal" if verify else ""
    ax.set_title(f"Hopf curves, the unstable region they enclose shaded{runs}", fontsize=10)
    ax.grid(True, alpha=0.3)
    return ax.figure


def _draw_curves(ax: Any, curves: Sequence[Doc], lines: Sequence[np.ndarray], parameter: str,
                 across: str, style: Mapping[str, Any], label: str) -> None:
    """Hopf curves, their TP (nose, a triangle) and codimension-2 points (stars), labelled."""
    color = style.get("color", "k")
    for k, (curve, line) in enumerate(zip(curves, lines)):
        ax.plot(line[:, 0], line[:, 1], **style, label=label if k == 0 else None)
        for pt in curve["points"]:
            if pt.get("label") in ("GH", "BT", "ZH", "HH", "TP"):
                at = (pt["params"][parameter], pt["params"][across])
                ax.plot(*at, ">" if pt["label"] == "TP" else "*", color=color, markersize=6)
                ax.annotate(pt["label"], at, textcoords="offset points", xytext=(4, 4),
                            fontsize=8, color=color)


def _box_limits(ax: Any, box: Any) -> None:
    for (lo, hi), set_lim in zip(box, (ax.set_xlim, ax.set_ylim)):
        pad = 0.03 * (hi - lo or 1.0)  # room for the verdict letters at the edges
        set_lim(lo - pad, hi + pad)


def _mark_boundary_runs(ax: Any, doc: Doc, parameter: str, across: str) -> None:
    """The runs beside the curves: diamonds coloured by verdict, a cross on any that
    disagrees with the side of the curve it was placed on."""
    runs = doc["runs"]
    for verdict in sorted({r["verdict"] for r in runs}):
        these = [r for r in runs if r["verdict"] == verdict]
        ax.scatter([r[parameter] for r in these], [r[across] for r in these], marker="D", s=28,
                   color=VERDICT_COLORS.get(verdict, "k"), edgecolors="k", linewidths=0.6,
                   zorder=5, label=f"runs {doc['margin']:.0%} beside the curves: {verdict}")
    wrong = [r for r in runs if not r["agrees"]]
    if wrong:
        ax.scatter([r[parameter] for r in wrong], [r[across] for r in wrong], marker="x", s=60,
                   color="k", zorder=6, label="disagrees with the curves")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))


def boundary_compare_figure(sweep: Doc, first: Sequence[Doc], second: Sequence[Doc],
                            labels: Sequence[str]) -> Any:
    """Two models' Hopf curves in the same box (the sweep's): the first black and solid, the
    second blue and dashed, each with its noses (TP) marked."""
    parameter, across = sweep["parameter"], sweep["across"]
    ax = _figure((7, 4.5)).add_subplot()
    for curves, style, label in ((first, dict(color="k", linewidth=1.5), labels[0]),
                                 (second, dict(color="tab:blue", linewidth=1.2, linestyle="--"),
                                  labels[1])):
        _draw_curves(ax, curves, curve_lines(curves, parameter, across), parameter, across,
                     style, label)
    _box_limits(ax, sweep_box(sweep))
    _label_axes(ax, sweep, parameter, across)
    if first or second:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("Hopf curves of two models", fontsize=10)
    ax.grid(True, alpha=0.3)
    return ax.figure


def _label_axes(ax: Any, doc: Doc, x: str, y: str) -> None:
    """Axis labels of the parameters x and y with their units (drawn as stored: parameters
    in their own units)."""
    units = doc.get("units") or {}
    ax.set_xlabel(unit_label(units, x))
    ax.set_ylabel(unit_label(units, y))


def _mark_verdicts(ax: Any, verify: Doc, parameter: str, across: str) -> None:
    for run in verify["runs"]:
        verdict = run["verdict"]
        ax.text(run[parameter], run[across], verdict, ha="center", va="center", fontsize=11,
                fontweight="bold", color=VERDICT_COLORS.get(verdict, "k"), zorder=4,
                bbox=dict(boxstyle="circle,pad=0.15", facecolor="white", edgecolor="none", alpha=0.7))


def verify_figure(verify: Doc) -> Any:
    """The time-domain verdicts on their grid, coloured by verdict; along one axis, over
    their fitted growth rates."""
    if len(verify["axes"]) == 1:
        return _verify_line(verify, verify["axes"][0])
    x_name, y_name = verify["axes"]
    ax = _figure((7, 4.5)).add_subplot()
    xs = [r[x_name] for r in verify["runs"]]
    ys = [r[y_name] for r in verify["runs"]]
    ax.scatter(xs, ys, s=0)  # sets the limits to the grid
    _mark_verdicts(ax, verify, x_name, y_name)
    pad_x = 0.05 * (max(xs) - min(xs) or 1.0)
    pad_y = 0.05 * (max(ys) - min(ys) or 1.0)
    ax.set_xlim(min(xs) - pad_x, max(xs) + pad_x)
    ax.set_ylim(min(ys) - pad_y, max(ys) + pad_y)
    _label_axes(ax, verify, x_name, y_name)
    ax.set_title("time-domain runs: s stable, u unstable, m marginal")
    ax.grid(True, alpha=0.3)
    return ax.figure


def _verify_line(verify: Doc, name: str) -> Any:
    """The verdicts of a line of runs along `name`, each at its fitted growth rate (a run
    without a finite rate on the zero line)."""
    runs = [{**r, "rate": r["growth_rate"] if r.get("growth_rate") is not None else 0.0}
            for r in verify["runs"]]
    ax = _figure((7, 4.5)).add_subplot()
    xs, ys = [r[name] for r in runs], [r["rate"] for r in runs]
    ax.plot(xs, ys, color="0.6", linewidth=0.8)
    ax.axhline(0.0, color="k", linewidth=0.8)
    _mark_verdicts(ax, {"runs": runs}, name, "rate")
    pad_x = 0.05 * (max(xs) - min(xs) or 1.0)
    pad_y = 0.1 * (max(ys) - min(ys) or max(abs(y) for y in ys) or 1.0)
    ax.set_xlim(min(xs) - pad_x, max(xs) + pad_x)
    ax.set_ylim(min(min(ys), 0.0) - pad_y, max(max(ys), 0.0) + pad_y)
    ax.set_xlabel(unit_label(verify.get("units") or {}, name))
    ax.set_ylabel("fitted growth rate (1/s)")
    ax.set_title("time-domain runs: s stable, u unstable, m marginal")
    ax.grid(True, alpha=0.3)
    return ax.figure


def figures(folder: Path) -> dict[str, Any]:
    """Figure name -> figure, for every result document in `folder`."""
    def read(name: str) -> Optional[dict]:
        path = folder / name
        return json.loads(path.read_text(encoding="utf-8")) if path.exists() else None

    out: dict[str, Any] = {}
    branch, sweep, verify = read("branch.json"), read("sweep.json"), read("verify.json")
    if branch is not None:
        y = branch.get("plot_state", "norm")
        out["branch"] = branch_figure(Branch.from_dict(branch), y, branch.get("units") or {},
                                      read_families(folder / CYCLES_FOLDER))
    if sweep is not None:
        out["sweep"] = sweep_figure(sweep)
        on_plane = verify is not None and {sweep["parameter"], sweep["across"]} <= set(verify["axes"])
        curves = _curve_docs(folder)
        out["boundary"] = (curve_boundary_figure(sweep, curves, verify if on_plane else None,
                                                 read("boundary_runs.json"))
                           if curves else boundary_figure(sweep, verify if on_plane else None))
        compared = read("boundary_compare.json")
        if compared is not None:
            out["boundary_compare"] = boundary_compare_figure(
                sweep, curves, _curve_docs(folder / "second"), compared["labels"])
        levels = _families_by_level(folder / CYCLES_FOLDER, sweep["across"])
        if levels and branch is not None and branch.get("plot_state", "norm") != "norm":
            out["amplitude_map"] = amplitude_map_figure(sweep, levels, branch["plot_state"],
                                                        branch.get("units") or {})
    if verify is not None:
        out["verify"] = verify_figure(verify)
    cycles = _cycles_folder_figure(folder)
    if cycles is not None:
        out["cycles"] = cycles
    return out


def _curve_docs(folder: Path) -> list[dict]:
    """The Hopf curves (hopf_curve_<k>.json) in `folder`, in the order of k."""
    return [json.loads(f.read_text(encoding="utf-8"))
            for f in sorted(folder.glob("hopf_curve_*.json"),
                            key=lambda f: int(f.stem.rpartition("_")[2]))]


def read_families(folder: Path) -> list["CycleBranch"]:
    """The families of cycles (cycles_<k>.json) in `folder`, in the order of k."""
    from continuation import CycleBranch

    files = sorted(folder.glob("cycles_*.json"), key=lambda f: int(f.stem.split("_")[-1]))
    return [CycleBranch.from_dict(json.loads(f.read_text(encoding="utf-8"))) for f in files]


def _families_by_level(folder: Path, across: str) -> dict[float, list["CycleBranch"]]:
    """The families of the sweep's branches, in folder/<across>=<level>/, by level."""
    levels = {}
    for sub in folder.glob(f"{across}=*"):
        found = read_families(sub)
        if found:
            levels[float(sub.name.partition("=")[2])] = found
    return dict(sorted(levels.items()))


def draw_all(folder: Path, names: Sequence[str] = (), overwrite: bool = True) -> list[Path]:
    """Draw the figures of `folder` (only `names`, if given) beside the files, in the formats
    of `results.figure_formats`."""
    found = figures(folder)
    if not found:
        raise FileNotFoundError(f"{folder}: no branch.json, sweep.json, verify.json or "
                                "cycles_<k>.json (with its manifest.json) to plot")
    written: list[Path] = []
    for name, fig in found.items():
        if not names or name in names:
            written += save_figure(fig, folder / f"{name}.png", overwrite=overwrite)
    return written


# ---- fmubif compare --------------------------------------------------------------------------

COLORS = ("tab:blue", "tab:orange")
WIDTHS = (4.0, 1.5)  # A broad beneath B: where they agree, both stay visible


def comparison_figure(comparison: "Comparison", y: str = "norm") -> Any:
    """Both branches, B in A's coordinates: the branch on top (stable solid, unstable dashed,
    labels), the largest real part of the eigenvalues below (where both have them)."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    a, b = comparison.branch_a, comparison.branch_b_in_a
    assert a is not None and b is not None
    fig = Figure(figsize=(7, 6))
    top, bottom = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    for branch, color, width in zip((a, b), COLORS, WIDTHS):
        drawn = len(top.lines)
        plot_branch(branch, y=y, ax=top, color=color)
        for line in top.lines[drawn:]:
            if line.get_linestyle() != "None":  # the branch, not its markers
                line.set_linewidth(width)
        leading = _leading(branch)
        if leading is not None:
            bottom.plot(branch.p, leading, color=color, linewidth=width)
    labels = [f"A: {comparison.names[0]}", f"B: {comparison.names[1]} (in A's coordinates)"]
    top.legend([Line2D([], [], color=c, linewidth=w) for c, w in zip(COLORS, WIDTHS)], labels,
               loc="best", fontsize=8)
    verdict = "agree within" if comparison.passed else "DIFFER beyond"
    top.set_title(f"{comparison.names[0]} vs {comparison.names[1]}: {verdict} the tolerances")
    top.set_xlabel("")
    bottom.axhline(0.0, color="k", linewidth=0.8)
    bottom.set_xlabel(a.parameter)
    bottom.set_ylabel("max Re(eigenvalue)")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    return fig


def _leading(branch: Branch) -> Optional[np.ndarray]:
    if not all(pt.eigenvalues.size for pt in branch.points):
        return None  # a CSV branch: no eigenvalues
    return np.array([pt.eigenvalues.real.max() for pt in branch.points])
