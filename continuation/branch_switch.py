"""Branch switching at a simple branch point (BP): `switch_branch`.

At a branch point u* = (x*, lam*) of H(u) = f(x, p(lam)) = 0 the n x (n+1) Jacobian H_u
has rank n - 1: a two-dimensional null space with orthonormal basis phi1, phi2 and a left
null vector psi (from the SVD of H_u). The tangents of both branches through u* lie in the
null space, t = alpha phi1 + beta phi2, and differentiating H(u(s)) = 0 twice and
projecting on psi gives the algebraic branching equation

    psi . H_uu[t, t] = c11 alpha^2 + 2 c12 alpha beta + c22 beta^2 = 0,

c_ij = psi . H_uu[phi_i, phi_j], here from second differences of H along phi1, phi2 and
phi1 +- phi2. With (alpha, beta) = (cos th, sin th) it reads M + R cos(2 th - phi) = 0,
M = (c11 + c22)/2, R cos phi = (c11 - c22)/2, R sin phi = c12: two tangents if R > |M|,
i.e. c12^2 > c11 c22 (the branches cross transversally). One is the known branch's (the
secant through the branch points beside the BP tells which); the other starts the new
branch: a pseudo-arclength step ds along it from u*, corrected on H(u) = 0,
t . (u - u*) = ds, then `continue_equilibrium` from there, away from u*.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from . import events as ev
from .arclength import continue_equilibrium
from .branch import Branch, BranchPoint, SpecialPoint
from .newton import solve_bordered
from .options import ContinuationOptions
from .system import EvaluationError, ExtendedSystem, System, parameter_index

Array = np.ndarray
# Second differences of H along the null vectors, Richardson-extrapolated from h and 2h
# (error ~h^4 + eps/h^2, ~1e-8 relative at h = 1e-2 for smooth f, as in normal_form):
# the tangent needs only to be good enough for the predictor, Newton does the rest.
SECOND_STEP = 1e-2
# At a located BP the smallest singular value of H_u is ~|H_uu| times the location error
# (~1e-11); one above this, relative to the largest, means H_u has full rank there.
RANK_TOL = 1e-6
# A tangent with a parameter component below this is vertical (a pitchfork's new branch):
# its orientation is then taken from its largest state component instead.
VERTICAL = 1e-6


def switch_branch(system: System, branch: Branch, bp: SpecialPoint,
                  options: ContinuationOptions, direction: int = 1) -> Branch:
    """The other branch through the branch point `bp` of `branch`, continued with
    `options` (its parameter must be the branch's; its `direction` is set here).

    direction +1 follows the half of the new branch whose tangent at the BP has a
    positive parameter component, -1 the other half; for a vertical tangent (the new
    branch of a pitchfork) +1 is the half along which the state component that changes
    most increases. The result starts at the BP (label BP) and carries the tangent, the
    branching-equation coefficients and the singular values under
    diagnostics["branch_switch"]; failures give success False and a message.
    """
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction}")
    if bp.label != "BP":
        raise ValueError(f"not a branch point: {bp.label}")
    index = parameter_index(system, branch.parameter)
    if parameter_index(system, options.parameter) != index:
        raise ValueError(f"options continue {options.parameter!r}, the branch "
                         f"{branch.parameter!r}")
    values = {**branch.fixed, branch.parameter: bp.p}
    p_bp = np.array([values[name] for name in system.parameter_names], dtype=float)
    ext = ExtendedSystem(system, p_bp, index)
    u_bp = np.append(np.asarray(bp.x, dtype=float), bp.p)
    empty = Branch(branch.parameter, dict(branch.fixed), list(branch.state_names))
    try:
        t_new, t_old, info = branch_tangents(ext, u_bp, known_tangent(branch, bp))
        t_new = direction * oriented(t_new)
        u1 = _first_point(ext, u_bp, t_new, t_old, options)
        # continue away from u*: towards the parameter side the tangent at u1 points to
        t1 = ev.tangent(ext.H_u(u1), t_new)
    except (EvaluationError, np.linalg.LinAlgError, ValueError) as exc:
        empty.success, empty.message = False, f"no second branch at the BP: {exc}"
        empty.diagnostics = {"nfev": ext.nfev, "njev": ext.njev}
        return empty
    opts = replace(options, direction=1 if t1[-1] >= 0 else -1)
    p1 = ext.params(u1[-1])
    new = continue_equilibrium(system, u1[:-1], p1, opts)
    info["tangent"] = [float(v) for v in t_new]
    return _with_branch_point(new, branch, bp, ext, info, t1)


def known_tangent(branch: Branch, bp: SpecialPoint) -> Array:
    """The secant through the points of `branch` on either side of the BP, in (x, p)."""
    k = bp.index
    if k is None or not 0 < k < len(branch.points) - 1:
        raise ValueError("the BP has no branch points on both sides")
    a, b = branch.points[k - 1], branch.points[k + 1]
    d = np.append(b.x - a.x, b.p - a.p)
    return d / np.linalg.norm(d)


def branch_tangents(ext: ExtendedSystem, u: Array, t_known: Array
                    ) -> tuple[Array, Array, dict]:
    """The unit tangents at the BP u of the new branch and of the known one (the root of
    the algebraic branching equation nearest t_known, up to sign), and what they were
    computed from."""
    U, sigma, Vt = np.linalg.svd(ext.H_u(u))
    if sigma[-1] > RANK_TOL * max(1.0, sigma[0]):
        raise ValueError(f"H_u has full rank at the point (smallest singular value "
                         f"{sigma[-1]:.3g}): not a branch point")
    psi, phi = U[:, -1], Vt[-2:]  # left null vector; basis of the null space
    h = SECOND_STEP * max(1.0, np.linalg.norm(u, np.inf))

    def q(d: Array) -> float:
        return float(psi @ _second(ext, u, d, h))
    c11, c22 = q(phi[0]), q(phi[1])
    c12 = 0.25 * (q(phi[0] + phi[1]) - q(phi[0] - phi[1]))
    mean, radius = 0.5 * (c11 + c22), np.hypot(0.5 * (c11 - c22), c12)
    info = {"bep_coefficients": [c11, c12, c22], "singular_values": [float(s) for s in sigma]}
    if not radius > abs(mean):
        raise ValueError(f"the branching equation has no two real roots (c11 = {c11:.3g}, "
                         f"c12 = {c12:.3g}, c22 = {c22:.3g}): not a simple branch point")
    phase, spread = np.arctan2(c12, 0.5 * (c11 - c22)), np.arccos(-mean / radius)
    roots = [(phase + sign * spread) / 2 for sign in (1, -1)]
    tangents = [np.cos(th) * phi[0] + np.sin(th) * phi[1] for th in roots]
    t_new, t_old = sorted(tangents, key=lambda t: abs(t @ t_known))
    info["angle_to_known"] = float(np.arccos(min(1.0, abs(t_new @ t_old))))
    return t_new, t_old, info


def oriented(t: Array) -> Array:
    """t with its parameter component positive, or for a vertical t its largest state
    component."""
    key = t[-1] if abs(t[-1]) > VERTICAL else t[np.argmax(np.abs(t[:-1]))]
    return t if key > 0 else -t


def _second(ext: ExtendedSystem, u: Array, d: Array, h: float) -> Array:
    """H_uu[d, d] by central second differences, Richardson-extrapolated."""
    H0 = ext.H(u)

    def d2(h: float) -> Array:
        return (ext.H(u + h * d) - 2.0 * H0 + ext.H(u - h * d)) / h ** 2
    return (4.0 * d2(h) - d2(2.0 * h)) / 3.0


def _first_point(ext: ExtendedSystem, u_bp: Array, t: Array, t_old: Array,
                 options: ContinuationOptions) -> Array:
    """The new branch's point at arclength options.steps.ds from u_bp along t (t_old: the
    known branch's tangent, onto which the corrector must not have fallen back)."""
    steps = options.steps
    res = solve_bordered(ext, u_bp + steps.ds * t, t, float(t @ u_bp) + steps.ds,
                         steps.newton_tol, steps.residual_tol, steps.max_newton_iter)
    if not res.converged:
        raise ValueError(f"first step on the new branch: {res.message}")
    d = res.u - u_bp
    d /= np.linalg.norm(d)
    # seen from u*, a point of the new branch lies along t, one of the known along t_old
    if abs(d @ t_old) >= abs(d @ t):
        raise ValueError(f"the first step fell back onto the known branch (cosines "
                         f"{abs(d @ t_old):.3g} to its tangent, {d @ t:.3g} to the new one; "
                         "try another ds)")
    if not options.p_min <= res.u[-1] <= options.p_max:
        raise ValueError(f"the first point {res.u[-1]:.10g} is outside "
                         f"[{options.p_min}, {options.p_max}]")
    return res.u


def _with_branch_point(new: Branch, old: Branch, bp: SpecialPoint, ext: ExtendedSystem,
                       info: dict, t1: Array) -> Branch:
    """The new branch with the BP as its first point (label BP), counts merged."""
    if not new.points:
        new.message = f"no second branch at the BP: {new.message}"
        return new
    warnings = list(new.diagnostics.get("warnings", []))
    if len(new.points) > 1:
        step = np.append(new.points[1].x - new.points[0].x, new.points[1].p - new.points[0].p)
        if step @ t1 < 0:
            warnings.append("the new branch turned back towards the BP after its first point")
    new.points[0].label = None  # the branch starts at the BP, not at its first step
    source = old.points[bp.index]
    new.points.insert(0, BranchPoint(source.p, source.x.copy(), source.eigenvalues.copy(),
                                     source.stable, "BP", source.stability))
    for sp in new.special:
        sp.index += 1
    new.special.insert(0, SpecialPoint("BP", bp.p, np.array(bp.x, dtype=float), index=0))
    new.diagnostics = {**new.diagnostics, "warnings": warnings,
                       "nfev": new.diagnostics.get("nfev", 0) + ext.nfev,
                       "njev": new.diagnostics.get("njev", 0) + ext.njev,
                       "branch_switch": info}
    return new
