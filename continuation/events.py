"""Test functions of special points, their detection between two branch points, and their
localisation by Brent's method (`bracketed_root`) on the pseudo-arclength s of the
segment.

Test functions, each continuous along the branch and zero at its special point:
  LP  the parameter component of the unit tangent;
  BP  det [[H_u], [t^T]]: nonzero at regular points (also at folds), changes sign at a
      simple branch point; with the segment's fixed tangent t0 in place of t its sign is
      the same, since det [[H_u], [v^T]] = (v . t) det [[H_u], [t^T]];
  HB  Re of the eigenvalue followed from one end of the segment to the other (the one
      nearest the linear interpolation of its end values): smooth, unlike eigenvalue
      counts, and free of the neutral saddles that bialternate products also detect.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from .eigen import EigenSolver, is_complex
from .newton import factor

Array = np.ndarray


@dataclass
class PointData:
    """A converged branch point with what the next step and the test functions need."""

    u: Array
    H_u: Array
    t: Array          # unit tangent, oriented along the direction of continuation
    lu: tuple         # LU factors of [[H_u], [t^T]]: the chord matrix of the next step
    det_sign: float   # sign of det [[H_u], [t^T]]  (BP test)
    logdet: float     # log |det [[H_u], [t^T]]|, to scale the BP test function
    eigs: Array
    tol: Array        # error bound of each eigenvalue (eigen.eigenvalue_tolerances)


@dataclass
class Event:
    label: str                        # "LP", "BP" or "HB"
    pair: Optional[tuple[complex, complex]] = None  # HB: crossing eigenvalue at both ends


def tangent(H_u: Array, t_ref: Array) -> Array:
    """Unit null vector t of H_u with t . t_ref > 0."""
    z = np.linalg.solve(np.vstack([H_u, t_ref[None, :]]), np.eye(H_u.shape[1])[-1])
    return z / np.linalg.norm(z)


def lu_det(lu: tuple) -> tuple[float, float]:
    """(sign, log|det|) of a matrix from its scipy LU factors."""
    factors, piv = lu
    d = np.diag(factors)
    swaps = np.count_nonzero(piv != np.arange(piv.size))
    sign = (-1.0) ** swaps * np.prod(np.sign(d))
    with np.errstate(divide="ignore"):
        return float(sign), float(np.sum(np.log(np.abs(d))))


def detect(a: PointData, b: PointData, detect_fold: bool, detect_bp: bool,
           detect_hopf: bool) -> list[Event]:
    """Special points between consecutive points a and b."""
    events = []
    # each test compares "negative" with "not negative", so that a test function that is
    # exactly zero at a branch point still counts as crossing on one of its segments
    bp = detect_bp and (a.det_sign < 0) != (b.det_sign < 0)
    if bp:
        events.append(Event("BP"))
    # at a branch point the branch may also turn; report it once, as BP
    if detect_fold and not bp and (a.t[-1] < 0) != (b.t[-1] < 0):
        events.append(Event("LP"))
    if detect_hopf:
        events += [Event("HB", pair) for pair in hopf_crossings(a.eigs, b.eigs)]
    return events


def hopf_crossings(eigs_a: Array, eigs_b: Array) -> list[tuple[complex, complex]]:
    """Complex eigenvalues (Im > 0) of b whose nearest eigenvalue of a lies on the other
    side of the imaginary axis: pairs crossing it between a and b."""
    pairs = []
    for lam_b in eigs_b:
        if lam_b.imag <= 0 or not is_complex(lam_b):
            continue
        lam_a = eigs_a[np.argmin(np.abs(eigs_a - lam_b))]
        if is_complex(lam_a) and (lam_a.real < 0) != (lam_b.real < 0):
            pairs.append((complex(lam_a), complex(lam_b)))
    return pairs


def test_function(event: Event, a: PointData, s_end: float, eig: EigenSolver
                  ) -> Callable[[float, Array], float]:
    """psi(s, H_u(s)) of the event on the segment from a (s = 0) to its end (s = s_end)."""
    if event.label == "LP":
        return lambda s, H_u: tangent(H_u, a.t)[-1]
    if event.label == "BP":
        def bp(s: float, H_u: Array) -> float:
            sign, logdet = lu_det(factor(np.vstack([H_u, a.t[None, :]])))
            return sign * np.exp(logdet - a.logdet)
        return bp
    lam_a, lam_b = event.pair

    def hb(s: float, H_u: Array) -> float:
        target = lam_a + (lam_b - lam_a) * s / s_end
        return eig.nearest(H_u[:, :-1], target).real
    return hb


def locate(psi: Callable[[float], float], s_end: float, xtol: float) -> float:
    """Root of psi on [0, s_end] (psi changes sign there)."""
    return bracketed_root(psi, 0.0, s_end, xtol)


def bracketed_root(f: Callable[[float], float], a: float, b: float, xtol: float,
                   rtol: float = 4 * np.finfo(float).eps, maxiter: int = 200) -> float:
    """A root of f between a and b, where f changes sign, to xtol + rtol |x|: Brent's method
    (R. P. Brent, Algorithms for Minimization without Derivatives, 1973, ch. 4): inverse
    quadratic or secant steps from the best iterate while they stay inside the bracket and
    shrink fast enough, bisection otherwise, and every step at least the tolerance. Written
    here since scipy.optimize.brentq would bring scipy.optimize, whose import costs a small
    FMU's command more than its continuation (0.24 s)."""
    fa, fb = float(f(a)), float(f(b))
    if fa == 0.0 or fb == 0.0:
        return a if fa == 0.0 else b
    if np.sign(fa) == np.sign(fb):
        raise ValueError(f"f({a:.10g}) = {fa:.3g} and f({b:.10g}) = {fb:.3g} have the same "
                         f"sign: no bracketed root")
    c, fc = a, fa            # b, c bracket the root; a is the previous iterate
    d = e = b - a            # the last step and the one before
    for _ in range(maxiter):
        if np.sign(fb) == np.sign(fc):
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):  # b the best estimate
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 0.5 * (xtol + rtol * abs(b))
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0.0:
            return b
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:  # two points: the secant
                p, q = 2.0 * m * s, 1.0 - s
            else:       # three: inverse quadratic interpolation
                q, r = fa / fc, fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            p = abs(p)
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q   # the interpolation step
            else:
                d = e = m         # it would leave the bracket or shrink too slowly
        else:
            d = e = m
        a, fa = b, fb
        b += d if abs(d) > tol else np.copysign(tol, m)
        fb = float(f(b))
    raise RuntimeError(f"no root to {xtol:.3g} between {b:.10g} and {c:.10g} in {maxiter} "
                       f"evaluations")
