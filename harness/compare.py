"""Two models that claim to be the same system, compared (issue 10).

Model B's variables are matched to model A's through a mapping (`harness.mapping`), and
everything is compared in A's names, order and units:

- parameters: every matched parameter's value (each FMU's own start values, with the values
  asked for), the ones that differ listed;
- derivatives: both settled; at A's equilibrium and at `samples` states around it
  (x = x_eq + amplitude * nominal * N(0, 1), seeded) f_B(T x), turned back into A's
  coordinates, against f_A(x), scaled by A's nominals (derivatives scale like their states);
- eigenvalues of the Jacobian at each equilibrium: invariant under the change of
  coordinates, paired by a least-distance assignment;
- with a continuation parameter, both branches (their polylines, their stability) and their
  special points: label, parameter value, omega, and the first Lyapunov coefficient: its
  sign (the criticality) always, its value only when no state is scaled, since l1 depends on
  the scaling of the coordinates.

Stored branches (branch.json or CSV) are compared the same way, without any FMU.
Every comparison is |a - b| <= atol + rtol * scale with the scale it states (`Tolerances`).

compare.json ("schema": "fmubif.compare/1"): "a" and "b" (the FMU record and the values
set, or the branch file), "mapping" (the links, with scale and offset, and what is only in
A or only in B), then one section per comparison, each with its own "passed": "parameters"
("differ"), "derivatives" ("max_scaled_difference", "max_relative", "worst", "per_state",
"equilibrium", "failed"), "eigenvalues" ("a", "b" as [re, im] pairs), "branches"
("max_distance", "stability_contradicted_at"), "special_points" ("pairs", "unmatched");
a section not computed is null. Then "tolerances" and "passed" (every section passed).
`format_table` is the table `fmubif compare` prints, `write_files` the files it writes.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from continuation import Branch, BranchPoint, SpecialPoint

from . import plots
from .analysis import BranchRequest, fmu_record, run_branch
from .branch_csv import read_branch, write_branch_csv
from .errors import FmiCallError, NonFiniteError
from .fmi import archive
from .fmi.fmu import FmuModel
from .fmi.system import FmuSystem
from .mapping import Correspondence, Link, MappingError, MappingFile, Names, match
from .results import figure_files, save_figure, write_json_atomic
from .settle import SettleOptions, settle

SCHEMA = "fmubif.compare/1"
DIFFERENT = 3  # exit code of `fmubif compare`: a difference exceeds the tolerances
_NO_P = np.zeros(0)


@dataclass(frozen=True)
class Tolerances:
    """Two numbers agree when |a - b| <= atol + rtol * scale.

    rtol: parameter values (scale max(|a|, |b|)); equilibria (max(|x|, nominal)); derivatives
        (the largest |f_i| / nominal_i of that state over the samples); eigenvalues (the
        spectral radius); special points' parameter (max(|p|, the branch's span)) and omega.
        Round-off between equivalent FMUs is ~1e-15; 1e-6 leaves room for FMUs whose
        Jacobians are finite differences (~1e-8) and for Newton's tolerance on equilibria.
    atol: 1/s, the floor of the scaled derivatives and the eigenvalues.
    branch_tol: the largest distance between the two branches' polylines in (p / span,
        x / scale), limited by the point spacing (a chord is not the curve), and the
        relative difference of l1 values (finite-difference normal forms).
    """

    rtol: float = 1e-6
    atol: float = 1e-9
    branch_tol: float = 1e-2


@dataclass(frozen=True)
class Sampling:
    """States where derivatives are compared: A's equilibrium, then samples - 1 states
    x_eq + amplitude * nominal * N(0, 1) from a generator seeded with `seed`."""

    samples: int = 20
    amplitude: float = 0.1
    seed: int = 0


@dataclass(frozen=True)
class CompareRequest:
    """Compare FMU B with FMU A.

    values: A's names and units, set in both (mapped into B); values_a: in A only;
    values_b: B's names, in B only (applied last). With `parameter`, both are settled at
    parameter = start and continued to stop (B through the mapping).
    """

    fmu_a: Path
    fmu_b: Path
    mapping: MappingFile = MappingFile()
    values: Mapping[str, float] = field(default_factory=dict)
    values_a: Mapping[str, float] = field(default_factory=dict)
    values_b: Mapping[str, float] = field(default_factory=dict)
    parameter: Optional[str] = None
    start: float = 0.0
    stop: float = 0.0
    points: int = BranchRequest.points
    sampling: Sampling = Sampling()
    tolerances: Tolerances = Tolerances()
    settle: SettleOptions = SettleOptions()


@dataclass
class Comparison:
    """The compare.json document and the branches behind it (B's also in A's coordinates)."""

    document: dict[str, Any]
    names: tuple[str, str]
    branch_a: Optional[Branch] = None
    branch_b: Optional[Branch] = None
    branch_b_in_a: Optional[Branch] = None

    @property
    def passed(self) -> bool:
        return bool(self.document["passed"])


# ---- matching --------------------------------------------------------------------------

def _assignment(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pairing of rows and columns of least total cost (Hungarian method)."""
    from scipy.optimize import linear_sum_assignment  # here: ~0.3 s to import, for compare only

    return linear_sum_assignment(cost)


def fmu_names(path: Path) -> Names:
    """States (in order) and settable Real parameters and inputs of an FMU, unopened."""
    md = archive.check_fmu(path)
    settable = [v.name for v in md.modelVariables if v.type == "Real"
                and v.causality in ("parameter", "input") and v.variability != "constant"]
    return Names(source=path, states=[u.variable.derivative.name for u in md.derivatives],
                 parameters=settable)


# ---- the comparisons -------------------------------------------------------------------

def compare_parameters(links: Sequence[Link], a: Mapping[str, float], b: Mapping[str, float],
                       tol: Tolerances) -> dict[str, Any]:
    """Matched parameter values, B's in A's units; exact to rtol * max(|a|, |b|)."""
    differ = []
    for link in links:
        va, vb = float(a[link.a]), link.to_a(float(b[link.b]))
        allowed = tol.rtol * max(abs(va), abs(vb))
        if abs(vb - va) > allowed:
            differ.append({"a": link.a, "b": link.b, "value_a": va, "value_b": float(b[link.b]),
                           "value_b_in_a": vb, "difference": vb - va, "allowed": allowed})
    return {"compared": len(links), "differ": differ, "passed": not differ}


def compare_derivatives(sys_a: FmuSystem, sys_b: FmuSystem, corr: Correspondence,
                        eq_a: np.ndarray, eq_b: np.ndarray, sampling: Sampling,
                        tol: Tolerances) -> dict[str, Any]:
    """f_B at the sampled states in B's coordinates, back in A's, against f_A."""
    nominal = sys_a.nominals
    rng = np.random.default_rng(sampling.seed)
    X = eq_a + sampling.amplitude * nominal * rng.standard_normal((sampling.samples, sys_a.n))
    X[0] = eq_a
    FA, failed_a = _rates(lambda x: sys_a.f(x, _NO_P), X)
    FB, failed_b = _rates(lambda x: corr.rate_to_a(sys_b.f(corr.x_to_b(x, sys_b.n), _NO_P)), X)
    failed = [{"sample": k, "a": failed_a.get(k), "b": failed_b.get(k)}
              for k in sorted(failed_a.keys() | failed_b.keys())]
    kept = np.ones(len(X), dtype=bool)
    kept[[f["sample"] for f in failed]] = False
    X, FA, FB = X[kept], FA[kept], FB[kept]
    diff = np.abs(FB - FA) / nominal
    scale = np.max(np.abs(FA) / nominal, axis=0)
    ok = diff <= tol.atol + tol.rtol * scale
    worst = np.max(diff, axis=0)
    relative = [float(w / s) if s > 0 else None for w, s in zip(worst, scale)]  # None: f_A = 0
    k, i = np.unravel_index(int(np.argmax(diff)), diff.shape)
    x_b = corr.x_to_a(eq_b)
    eq_diff = np.abs(x_b - eq_a)
    eq_allowed = tol.rtol * np.maximum(np.abs(eq_a), nominal)
    e = int(np.argmax(eq_diff / eq_allowed))
    return {
        "samples": sampling.samples, "amplitude": sampling.amplitude, "seed": sampling.seed,
        "max_scaled_difference": float(diff.max()),
        "max_relative": max((r for r in relative if r is not None), default=None),
        "within": bool(ok.all()),  # every derivative within its tolerance
        "failed": failed,  # states where an FMU refused: a difference unless both did
        "worst": {"state_a": corr.states[i].a, "state_b": corr.states[i].b,
                  "sample": int(np.flatnonzero(kept)[k]),
                  "x": X[k], "a": float(FA[k, i]), "b_in_a": float(FB[k, i]),
                  "allowed_scaled": float(tol.atol + tol.rtol * scale[i])},
        "per_state": [{"a": link.a, "b": link.b, "max_scaled_difference": float(worst[j]),
                       "scale": float(scale[j]), "relative": relative[j]}
                      for j, link in enumerate(corr.states)],
        "equilibrium": {"a": eq_a, "b_in_a": x_b,
                        "max_scaled_difference": float(np.max(eq_diff / nominal)),
                        "worst": {"state_a": corr.states[e].a, "state_b": corr.states[e].b,
                                  "a": float(eq_a[e]), "b_in_a": float(x_b[e]),
                                  "allowed": float(eq_allowed[e])},
                        "passed": bool(np.all(eq_diff <= eq_allowed))},
        "passed": bool(ok.all() and np.all(eq_diff <= eq_allowed)
                       and all((f["a"] is None) == (f["b"] is None) for f in failed)),
    }


def _rates(f: Callable[[np.ndarray], np.ndarray], X: np.ndarray
           ) -> tuple[np.ndarray, dict[int, str]]:
    """f at every row of X; where the FMU refuses (fmi2Error, non-finite values) NaN, and
    the error message by row. Row 0 is the settled equilibrium: a failure there is an error."""
    out, failed = np.full(X.shape, np.nan), {}
    out[0] = f(X[0])
    for k in range(1, len(X)):
        try:
            out[k] = f(X[k])
        except (FmiCallError, NonFiniteError) as exc:
            failed[k] = str(exc)
    return out, failed


def compare_eigenvalues(la: np.ndarray, lb: np.ndarray, tol: Tolerances) -> dict[str, Any]:
    """Eigenvalues paired by the assignment of least total distance, A's leading first."""
    la, lb = np.asarray(la, complex), np.asarray(lb, complex)
    rows, cols = _assignment(np.abs(la[:, None] - lb[None, :]))
    order = np.lexsort((-la[rows].imag, -la[rows].real))
    a, b = la[rows][order], lb[cols][order]
    diff = np.abs(a - b)
    radius = float(max(np.max(np.abs(la), initial=0.0), np.max(np.abs(lb), initial=0.0)))
    return {"a": [[v.real, v.imag] for v in a], "b": [[v.real, v.imag] for v in b],
            "difference": diff, "spectral_radius": radius,
            "allowed": tol.atol + tol.rtol * radius,
            "max_difference": float(diff.max(initial=0.0)),
            "max_relative": float(diff.max(initial=0.0) / radius) if radius > 0 else 0.0,
            "passed": bool(np.all(diff <= tol.atol + tol.rtol * radius))}


def branch_in_a(branch: Branch, corr: Correspondence, link: Link) -> Branch:
    """B's branch in A's parameter, states (the matched ones, A's order) and units."""
    back = {l.b: l for l in corr.parameters}
    fixed = {}
    for name, value in branch.fixed.items():  # B-only fixed parameters keep B's name
        l = back.get(name)
        fixed[name if l is None else l.a] = value if l is None else l.to_a(value)
    return Branch(
        parameter=link.a, fixed=fixed, state_names=[l.a for l in corr.states],
        points=[BranchPoint(link.to_a(pt.p), corr.x_to_a(pt.x), pt.eigenvalues, pt.stable, pt.label,
                            pt.stability)
                for pt in branch.points],
        special=[SpecialPoint(sp.label, link.to_a(sp.p), corr.x_to_a(sp.x), sp.omega,
                              sp.first_lyapunov, sp.criticality, sp.index, sp.first_lyapunov_error)
                 for sp in branch.special],
        success=branch.success, message=branch.message, diagnostics=dict(branch.diagnostics))


def restrict(branch: Branch, states: Sequence[str]) -> Branch:
    """The branch with only the states `states`, in that order."""
    index = [branch.state_names.index(s) for s in states]
    return Branch(
        parameter=branch.parameter, fixed=dict(branch.fixed), state_names=list(states),
        points=[BranchPoint(pt.p, pt.x[index], pt.eigenvalues, pt.stable, pt.label, pt.stability)
                for pt in branch.points],
        special=[SpecialPoint(sp.label, sp.p, sp.x[index], sp.omega, sp.first_lyapunov,
                              sp.criticality, sp.index, sp.first_lyapunov_error)
                 for sp in branch.special],
        success=branch.success, message=branch.message, diagnostics=dict(branch.diagnostics))


def _nearest_segments(points: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to the polyline `line` and the index of its nearest segment."""
    if len(line) == 1:
        return np.linalg.norm(points - line[0], axis=1), np.zeros(len(points), dtype=int)
    start, step = line[:-1], np.diff(line, axis=0)
    length2 = np.maximum(np.sum(step * step, axis=1), np.finfo(float).tiny)
    dist, seg = np.empty(len(points)), np.empty(len(points), dtype=int)
    for k, q in enumerate(points):  # one point at a time: memory n_segments * n_states
        t = np.clip(np.sum((q - start) * step, axis=1) / length2, 0.0, 1.0)
        d = np.linalg.norm(start + t[:, None] * step - q, axis=1)
        seg[k] = int(np.argmin(d))
        dist[k] = d[seg[k]]
    return dist, seg


def _one_way(u: np.ndarray, stable: np.ndarray, line: np.ndarray, line_stable: np.ndarray,
             p: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, list[float]]:
    """Distances of the points in [lo, hi] to the other polyline, and the parameter values
    where a point's stability contradicts its nearest segment of the other branch (a segment
    whose two ends differ holds the change of stability, and contradicts nothing)."""
    inside = (p >= lo) & (p <= hi)
    dist, seg = _nearest_segments(u[inside], line)
    ends = np.stack([line_stable[seg], line_stable[np.minimum(seg + 1, len(line_stable) - 1)]])
    contradicts = (ends[0] == ends[1]) & (ends[0] != stable[inside])
    return dist, [float(v) for v in p[inside][contradicts]]


def compare_branches(a: Branch, b: Branch, tol: Tolerances,
                     nominals: Optional[np.ndarray] = None) -> dict[str, Any]:
    """Two branches in the same parameter and states (B already in A's coordinates).

    Both are polylines in (p / span, x / scale), span the parameter range of A, scale the
    nominals, or for stored branches (no nominals) the largest |x| of each state but at
    least 1 in its unit: a branch at zero has no scale of its own, and its round-off must
    not become one. Over the parameter range they share: the farthest point of either from
    the other polyline, and the points whose stability the other branch contradicts."""
    if not a.points or not b.points:
        return {"passed": False, "note": "a branch has no points",
                "points": [len(a.points), len(b.points)]}
    span = float(np.ptp(a.p)) or 1.0
    if nominals is None:
        nominals = np.max(np.abs(np.vstack([a.x, b.x])), axis=0, initial=1.0)
    scale = np.where(nominals > 0, nominals, 1.0)
    ua = np.column_stack([a.p / span, a.x / scale])
    ub = np.column_stack([b.p / span, b.x / scale])
    lo, hi = max(a.p.min(), b.p.min()), min(a.p.max(), b.p.max())
    summary = {"points": [len(a.points), len(b.points)],
               "range_a": [float(a.p.min()), float(a.p.max())],
               "range_b": [float(b.p.min()), float(b.p.max())],
               "complete": [a.success, b.success], "messages": [a.message, b.message]}
    if lo > hi:
        return {**summary, "passed": False, "note": "the branches share no parameter range"}
    d_ab, bad_a = _one_way(ua, a.stable, ub, b.stable, a.p, lo, hi)
    d_ba, bad_b = _one_way(ub, b.stable, ua, a.stable, b.p, lo, hi)
    distance = float(max(d_ab.max(initial=0.0), d_ba.max(initial=0.0)))
    return {**summary, "overlap": [float(lo), float(hi)], "max_distance": distance,
            "stability_contradicted_at": {"a": bad_a, "b": bad_b},
            "passed": bool(distance <= tol.branch_tol and not bad_a and not bad_b)}


def compare_special_points(a: Branch, b: Branch, states_scaled: bool,
                           tol: Tolerances) -> dict[str, Any]:
    """Special points paired per label by the least total distance in the parameter."""
    if not all(br.diagnostics.get("labels", True) for br in (a, b)):
        return {"compared": False, "passed": True,
                "note": "a branch has no label column: special points not compared"}
    span = float(np.ptp(a.p)) if a.points else 0.0
    l1_note = ("l1 compared by sign only: the mapping scales states, and l1 depends on the "
               "scaling of the coordinates" if states_scaled else
               "l1 compared by sign and value (no state is scaled)")
    pairs, unmatched = [], []
    for label in sorted({sp.label for sp in a.special} | {sp.label for sp in b.special}):
        sa, sb = a.special_of(label), b.special_of(label)
        rows, cols = (_assignment(np.abs(np.subtract.outer([s.p for s in sa], [s.p for s in sb])))
                      if sa and sb else ([], []))
        pairs += [_special_pair(sa[i], sb[j], span, states_scaled, tol) for i, j in zip(rows, cols)]
        unmatched += [{"side": "a", "label": label, "p": sa[i].p}
                      for i in sorted(set(range(len(sa))) - set(rows))]
        unmatched += [{"side": "b", "label": label, "p": sb[j].p}
                      for j in sorted(set(range(len(sb))) - set(cols))]
    pairs.sort(key=lambda row: row["p_a"])
    return {"compared": True, "pairs": pairs, "unmatched": unmatched, "l1": l1_note,
            "passed": not unmatched and all(row["passed"] for row in pairs)}


def _special_pair(sa: SpecialPoint, sb: SpecialPoint, span: float, states_scaled: bool,
                  tol: Tolerances) -> dict[str, Any]:
    row: dict[str, Any] = {"label": sa.label, "p_a": sa.p, "p_b_in_a": sb.p,
                           "p_difference": sb.p - sa.p}
    row["p_allowed"] = tol.rtol * max(abs(sa.p), span)
    checks = [abs(sb.p - sa.p) <= row["p_allowed"]]
    if sa.omega is not None and sb.omega is not None:
        row.update(omega_a=sa.omega, omega_b=sb.omega, omega_difference=sb.omega - sa.omega,
                   omega_allowed=tol.atol + tol.rtol * abs(sa.omega))
        checks.append(abs(sb.omega - sa.omega) <= row["omega_allowed"])
    if sa.criticality is not None and sb.criticality is not None:
        row.update(criticality_a=sa.criticality, criticality_b=sb.criticality)
        checks.append(sa.criticality == sb.criticality)
    if sa.first_lyapunov is not None and sb.first_lyapunov is not None:
        row.update(l1_a=sa.first_lyapunov, l1_b=sb.first_lyapunov,
                   l1_value_compared=not states_scaled)
        if not states_scaled:
            row["l1_allowed"] = tol.branch_tol * abs(sa.first_lyapunov)
            checks.append(abs(sb.first_lyapunov - sa.first_lyapunov) <= row["l1_allowed"])
    row["passed"] = bool(all(checks))
    return row


# ---- the two entry points --------------------------------------------------------------

def _parameter_values(model: FmuModel, names: Sequence[str]) -> dict[str, float]:
    return dict(zip(names, map(float, model.get_real(model.value_references(names)))))


def _eigenvalues(system: FmuSystem, x: np.ndarray) -> np.ndarray:
    return np.linalg.eigvals(system.jac_x(x, _NO_P))


def compare_fmus(request: CompareRequest, progress: bool = False) -> Comparison:
    """Settle both FMUs, compare parameters, derivatives and eigenvalues, and with
    `request.parameter` both continuation branches and their special points."""
    tol = request.tolerances
    corr = match(request.mapping, fmu_names(request.fmu_a), fmu_names(request.fmu_b))
    here = {k: float(v) for k, v in request.values.items()}
    if request.parameter is not None:
        here[request.parameter] = float(request.start)
    values_a = {**here, **request.values_a}
    values_b = {**corr.values_to_b(here), **request.values_b}
    with FmuModel(request.fmu_a, start_values=values_a) as model_a, \
            FmuModel(request.fmu_b, start_values=values_b) as model_b:
        parameters = compare_parameters(
            corr.parameters, _parameter_values(model_a, [l.a for l in corr.parameters]),
            _parameter_values(model_b, [l.b for l in corr.parameters]), tol)
        sys_a, sys_b = FmuSystem(model_a), FmuSystem(model_b)
        eq_a = settle(sys_a, _NO_P, request.settle, progress=progress)
        eq_b = settle(sys_b, _NO_P, request.settle, progress=progress)
        derivatives = compare_derivatives(sys_a, sys_b, corr, eq_a.x, eq_b.x, request.sampling, tol)
        eigenvalues = compare_eigenvalues(_eigenvalues(sys_a, eq_a.x),
                                          _eigenvalues(sys_b, eq_b.x), tol)
        records = fmu_record(model_a), fmu_record(model_b)
        nominals = sys_a.nominals
        names = model_a.model_name, model_b.model_name
    document = {"schema": SCHEMA, "a": {"fmu": records[0], "values": values_a},
                "b": {"fmu": records[1], "values": values_b}, "mapping": corr.as_dict(),
                "parameters": parameters, "derivatives": derivatives, "eigenvalues": eigenvalues,
                "branches": None, "special_points": None}
    comparison = Comparison(document, names)
    if request.parameter is not None:
        link = corr.parameter(request.parameter)
        run_a = run_branch(BranchRequest(request.fmu_a, request.parameter, request.start,
                                         request.stop, values_a, request.points,
                                         settle=request.settle), progress=progress)
        run_b = run_branch(BranchRequest(request.fmu_b, link.b, link.to_b(request.start),
                                         link.to_b(request.stop), values_b, request.points,
                                         settle=request.settle), progress=progress)
        _add_branches(comparison, corr, link, run_a.branch, run_b.branch, nominals, tol)
    return _finish(comparison, tol)


def compare_stored(path_a: Path, path_b: Path, mapping: MappingFile = MappingFile(),
                   tolerances: Tolerances = Tolerances()) -> Comparison:
    """Two stored branches (branch.json or CSV): the states they share, stability, special
    points, and the fixed parameters both record."""
    a, b = read_branch(path_a), read_branch(path_b)
    corr = match(mapping, Names(path_a, a.state_names, [a.parameter, *a.fixed]),
                 Names(path_b, b.state_names, [b.parameter, *b.fixed]), complete=False)
    link = corr.parameter(a.parameter)
    if link.b != b.parameter:
        raise MappingError(mapping.path or path_b, f"A's branch is in {a.parameter!r}, which maps "
                           f"to {link.b!r}, but B's branch is in {b.parameter!r}")
    fixed = [l for l in corr.parameters if l.a != a.parameter]
    document = {"schema": SCHEMA, "a": {"branch": str(path_a)}, "b": {"branch": str(path_b)},
                "mapping": corr.as_dict(),
                "parameters": compare_parameters(fixed, a.fixed, b.fixed, tolerances),
                "derivatives": None, "eigenvalues": None, "branches": None, "special_points": None}
    comparison = Comparison(document, (Path(path_a).name, Path(path_b).name))
    _add_branches(comparison, corr, link, restrict(a, [l.a for l in corr.states]), b, None,
                  tolerances)
    return _finish(comparison, tolerances)


def _add_branches(comparison: Comparison, corr: Correspondence, link: Link, a: Branch,
                  b: Branch, nominals: Optional[np.ndarray], tol: Tolerances) -> None:
    b_in_a = branch_in_a(b, corr, link)
    comparison.branch_a, comparison.branch_b, comparison.branch_b_in_a = a, b, b_in_a
    comparison.document["branches"] = compare_branches(a, b_in_a, tol, nominals)
    comparison.document["special_points"] = compare_special_points(a, b_in_a,
                                                                   corr.states_scaled, tol)


def _finish(comparison: Comparison, tol: Tolerances) -> Comparison:
    document = comparison.document
    sections = [document[k] for k in ("parameters", "derivatives", "eigenvalues", "branches",
                                      "special_points") if document[k] is not None]
    document["tolerances"] = asdict(tol)
    document["passed"] = all(section["passed"] for section in sections)
    return comparison


# ---- the files and the table -------------------------------------------------------------

def result_files(out: Path, with_branches: bool) -> list[Path]:
    """What `write_files` writes in `out`: compare.json, with branches computed from FMUs both
    branches as JSON and CSV, and the figure."""
    names = ["compare.json"]
    if with_branches:
        names += ["branch_a.json", "branch_b.json", "branch_a.csv", "branch_b.csv"]
    return [out / n for n in names] + figure_files(out / "compare.png")


def write_files(comparison: Comparison, out: Path, y: str = "norm",
                overwrite: bool = False) -> list[Path]:
    """compare.json and, with branches, the figure (B in A's coordinates, state `y`) and the
    computed branches as JSON and CSV."""
    written = [write_json_atomic(out / "compare.json", comparison.document, overwrite)]
    if comparison.branch_a is None:
        return written
    written += save_figure(plots.comparison_figure(comparison, y), out / "compare.png", overwrite)
    fmus = comparison.document["a"].get("fmu"), comparison.document["b"].get("fmu")
    if fmus[0] is not None:  # computed here: keep both branches, for fmubif and for others
        for side, branch, fmu in (("a", comparison.branch_a, fmus[0]),
                                  ("b", comparison.branch_b, fmus[1])):
            written.append(write_json_atomic(out / f"branch_{side}.json", branch.to_dict(fmu=fmu),
                                             overwrite))
            written.append(write_branch_csv(branch, out / f"branch_{side}.csv",
                                            overwrite=overwrite))
    return written


def _g(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, (str, int)):
        return str(value)
    return f"{value:.10g}" if value == 0 or 1e-3 <= abs(value) < 1e7 else f"{value:.3e}"


def _complex(pair: list[float]) -> str:
    return f"{pair[0]:.8g}{pair[1]:+.8g}j"


def format_table(comparison: Comparison) -> str:
    """The largest difference of every check, every differing parameter and special point."""
    d = comparison.document
    rows: list[tuple[str, str, str, str, str, str, bool]] = []

    def row(check: str, item: str, a: Any, b: Any, diff: Any, allowed: Any, ok: bool) -> None:
        rows.append((check, item, _g(a), _g(b), _g(diff), _g(allowed), ok))

    par = d["parameters"]
    for p in par["differ"]:
        row("parameter", f"{p['a']} / {p['b']}", p["value_a"], p["value_b_in_a"], p["difference"],
            p["allowed"], False)
    if not par["differ"]:
        row("parameters", f"{par['compared']} matched", None, None, None, None, True)
    if d["derivatives"] is not None:
        eq = d["derivatives"]["equilibrium"]
        w = eq["worst"]
        row("equilibrium", f"{w['state_a']} / {w['state_b']}", w["a"], w["b_in_a"],
            w["b_in_a"] - w["a"], w["allowed"], eq["passed"])
        der = d["derivatives"]
        w = der["worst"]
        row("derivative", f"der({w['state_a']}), sample {w['sample']} of {der['samples']}",
            w["a"], w["b_in_a"], der["max_scaled_difference"], w["allowed_scaled"], der["within"])
        if der["failed"]:
            refused = [sum(f[s] is not None for f in der["failed"]) for s in "ab"]
            row("derivative", "sampled states refused", *refused, None, None,
                all((f["a"] is None) == (f["b"] is None) for f in der["failed"]))
        eig = d["eigenvalues"]
        k = int(np.argmax(eig["difference"]))
        row("eigenvalue", f"{k + 1} of {len(eig['a'])}", _complex(eig["a"][k]),
            _complex(eig["b"][k]),
            eig["max_difference"], eig["allowed"], eig["passed"])
    br = d["branches"]
    if br is not None:
        if "max_distance" in br:
            row("branch", f"distance over {_g(br['overlap'][0])}..{_g(br['overlap'][1])}", None,
                None, br["max_distance"], d["tolerances"]["branch_tol"], br["max_distance"]
                <= d["tolerances"]["branch_tol"])
            bad = br["stability_contradicted_at"]
            row("stability", "points contradicted", len(bad["a"]), len(bad["b"]), None, 0,
                not bad["a"] and not bad["b"])
        else:
            row("branch", br["note"], None, None, None, None, False)
        sp = d["special_points"]
        if sp["compared"]:
            for pair in sp["pairs"]:
                name = f"{pair['label']} at {_g(pair['p_a'])}"
                row(name, comparison.branch_a.parameter, pair["p_a"],
                    pair["p_b_in_a"], pair["p_difference"], pair["p_allowed"],
                    abs(pair["p_difference"]) <= pair["p_allowed"])
                if "omega_a" in pair:
                    row(name, "omega", pair["omega_a"], pair["omega_b"], pair["omega_difference"],
                        pair["omega_allowed"],
                        abs(pair["omega_difference"]) <= pair["omega_allowed"])
                if "criticality_a" in pair:
                    row(name, "criticality (l1 " + ("by value" if "l1_allowed" in pair else "sign")
                        + ")", pair["criticality_a"], pair["criticality_b"], None, None,
                        pair["criticality_a"] == pair["criticality_b"])
            for u in sp["unmatched"]:
                row(f"{u['label']} at {_g(u['p'])}", f"only in {u['side'].upper()}", None, None,
                    None, None, False)
        else:
            row("special points", sp["note"], None, None, None, None, True)
    head = ("check", "item", "A", "B (in A)", "difference", "allowed", "")
    table = [head] + [r[:6] + ("ok" if r[6] else "DIFFERS",) for r in rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(head))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in table]
    lines.insert(1, "-" * len(lines[0]))
    notes = [f"note: branch {side} stopped early: {message}"
             for side, complete, message in zip("AB", br["complete"], br["messages"])
             if not complete] if br is not None and "complete" in br else []
    return "\n".join(_header(comparison) + lines + notes + [_verdict(comparison)])


def _header(comparison: Comparison) -> list[str]:
    d = comparison.document
    side = {k: d[k].get("fmu", {}).get("path") if "fmu" in d[k] else d[k]["branch"] for k in "ab"}
    m = d["mapping"]
    only = [f"only in {s.upper()}: " + ", ".join(f"{k} {', '.join(v)}" for k, v in
                                                 m[f"only_in_{s}"].items() if v)
            for s in "ab" if any(m[f"only_in_{s}"].values())]
    return [f"A: {comparison.names[0]} ({side['a']})",
            f"B: {comparison.names[1]} ({side['b']})"
            + (f" through {m['file']}" if m["file"] else " (matched by name)"),
            f"matched {len(m['states'])} states and {len(m['parameters'])} parameters"
            + ("; " + "; ".join(only) if only else ""), ""]


def _verdict(comparison: Comparison) -> str:
    if comparison.passed:
        return "\nA and B agree within the tolerances"
    differ = [p["a"] if p["a"] == p["b"] else f"{p['a']} (B: {p['b']})"
              for p in comparison.document["parameters"]["differ"]]
    return (f"\nA and B DIFFER (exit code {DIFFERENT})"
            + (f"; parameters with different values: {', '.join(differ)}" if differ else ""))
