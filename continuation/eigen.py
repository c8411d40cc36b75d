"""Eigenvalues of f_x along a branch: all of them for small systems, the ones nearest the
imaginary axis for large ones (ARPACK shift-invert at shifts i*w along the axis)."""
from __future__ import annotations

from typing import Optional

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

from .options import ContinuationOptions

Array = np.ndarray

# An eigenvalue counts as complex when |Im| exceeds this, relative to max(1, |lambda|):
# LAPACK returns real eigenvalues of real matrices with Im exactly 0, ARPACK in complex
# arithmetic with Im ~ 1e-15; a Hopf pair has Im = omega, far above.
IMAG_TOL = 1e-8
# Relative accuracy of the eigenvalues of the shift walk (stability, detection); the
# critical eigenvalue of a special point is computed to machine precision.
WALK_TOL = 1e-10
# Stability tolerances: a factor over the first-order error bound of an eigenvalue, and the
# largest eigenvalue condition number used (a defective eigenvalue's is infinite).
SAFETY = 10.0
MAX_CONDITION = 1e8
# Most shifts of one walk up the imaginary axis. Steps grow at least geometrically away
# from the eigenvalues, so this is reached only by a spectrum dense along the whole axis.
MAX_SHIFTS = 200


def is_complex(lam: complex) -> bool:
    return abs(lam.imag) > IMAG_TOL * max(1.0, abs(lam))


def sort_by_real(eigs: Array) -> Array:
    """Rightmost first; for a conjugate pair the one with Im > 0 first."""
    eigs = np.asarray(eigs, dtype=complex)
    return eigs[np.lexsort((-eigs.imag, -eigs.real))]


def unstable_count(eigs: Array) -> int:
    """The number of eigenvalues with Re > 0."""
    return int(np.sum(np.real(eigs) > 0))


def stability(eigs: Array, tol: Array, n_critical: int = 0) -> str:
    """'unstable' when an eigenvalue lies right of the axis beyond its error bound `tol`,
    'stable' when all lie left of it beyond theirs, else 'neutral' (on the axis within the
    error: an undamped mode, a conserved quantity). The `n_critical` eigenvalues nearest
    the axis (relative to their bounds) are left out: at a located special point they sit
    on it."""
    re = np.real(eigs)
    keep = np.argsort(np.abs(re) / np.maximum(tol, np.finfo(float).tiny))[n_critical:]
    re, tol = re[keep], np.asarray(tol)[keep]
    if np.any(re > tol):
        return "unstable"
    return "stable" if np.all(re < -tol) else "neutral"


def eigenvalue_tolerances(J: Array, eigs: Array, relative_error: float,
                          noise: Optional[Array] = None,
                          vectors: Optional[tuple[Array, Array]] = None) -> Array:
    """An error bound of each eigenvalue of J, to first order: d lambda_i =
    y_i^H dJ x_i / (y_i^H x_i) with y_i, x_i its left and right eigenvectors, for a Jacobian
    whose entries err by `relative_error` of themselves (finite differences scale with each
    column's step; the eigen solver's backward error, n eps, is added) and by `noise`, an
    (n, n) matrix of absolute errors entry by entry (an FMU's measured noise):
        |d lambda_i| <= (rel |y_i|^T |J| |x_i| + |y_i|^T noise |x_i|) / |y_i^H x_i|.
    Neither term changes when J is scaled by a diagonal similarity, so a badly scaled
    Jacobian (states in metres and in newtons) is judged by its own accuracy, not by its
    largest entry. Without eigenvectors (the ARPACK walk) the normwise bound
    rel |J|_1 + |noise|_1 is used. SAFETY covers the first-order estimate."""
    rel = relative_error + J.shape[0] * np.finfo(float).eps
    errors = rel * np.abs(J) + (0.0 if noise is None else noise)
    if vectors is None:
        return np.full(len(eigs), SAFETY * np.linalg.norm(errors, 1))
    left, right = vectors
    left = left / np.linalg.norm(left, axis=0)
    right = right / np.linalg.norm(right, axis=0)
    componentwise = np.einsum("ij,ik,kj->j", np.abs(left), errors, np.abs(right))
    dots = np.maximum(np.abs(np.sum(left.conj() * right, axis=0)), 1.0 / MAX_CONDITION)
    return SAFETY * componentwise / dots


class EigenSolver:
    """Spectrum of f_x at the points of one branch.

    Dense (numpy.linalg.eigvals) for n <= dense_max_n. Above, ARPACK in complex
    shift-invert mode, at shifts i*w walking up the imaginary axis from 0 to w_max (a bound
    on |Im lambda| by Bendixson's theorem). Each shift returns its k nearest eigenvalues,
    so every eigenvalue in the disc through the farthest of them is found; the next shift
    sits on that disc's edge. The discs cover a band along the axis, of a depth computed
    at every point and kept as `min_depth`: up to ARPACK's convergence, every eigenvalue
    with Re > -min_depth is found, so "no computed eigenvalue unstable" means stable,
    and a pair cannot cross the axis unseen.
    """

    def __init__(self, n: int, options: ContinuationOptions) -> None:
        self.dense = n <= max(options.dense_max_n, 3)  # ARPACK needs k < n - 1
        self.k = min(options.n_eigs, n - 2)
        self.min_depth = float("inf")
        self.shifts = 0  # ARPACK runs, for the cost report

    def __call__(self, J: Array) -> Array:
        if self.dense:
            return sort_by_real(np.linalg.eigvals(J))
        eigs, depth, shifts = near_axis(J, self.k)
        self.min_depth = min(self.min_depth, depth)
        self.shifts += shifts
        return eigs

    def with_tolerances(self, J: Array, relative_error: float, noise: Optional[Array] = None
                        ) -> tuple[Array, Array]:
        """The eigenvalues (as __call__) and their error bounds (`eigenvalue_tolerances`),
        with eigenvectors where the spectrum is dense (none from the walk)."""
        if not self.dense:
            eigs = self(J)
            return eigs, eigenvalue_tolerances(J, eigs, relative_error, noise)
        eigs, left, right = sla.eig(J, left=True, right=True)
        order = np.lexsort((-eigs.imag, -eigs.real))
        eigs, left, right = eigs[order], left[:, order], right[:, order]
        return eigs, eigenvalue_tolerances(J, eigs, relative_error, noise, (left, right))

    def nearest(self, J: Array, target: complex) -> complex:
        """The eigenvalue nearest `target`."""
        if self.dense:
            eigs = np.linalg.eigvals(J)
        else:
            eigs = _arpack(J.astype(complex), 1, target)[0]
        return complex(eigs[np.argmin(np.abs(eigs - target))])


def near_axis(J: Array, k: int) -> tuple[Array, float, int]:
    """Eigenvalues of real J near the imaginary axis, the depth of the band along the axis
    (|Im| <= w_max) in which none is missed, and the number of shifts used."""
    Jc = J.astype(complex)
    w_max = _skew_bound(J)
    found, w, r_prev, step, depth, shifts = [], 0.0, None, 0.0, float("inf"), 0
    while True:
        vals, converged = _arpack(Jc, k, 1j * w, WALK_TOL)
        shifts += 1
        found.append(vals)
        # the disc that holds every eigenvalue near i*w; none is known if ARPACK failed
        r = float(np.max(np.abs(vals - 1j * w))) if converged and vals.size else 0.0
        depth = min(depth, r if r_prev is None else _overlap_depth(r_prev, r, step))
        if w >= w_max:  # the pairs of discs have covered the band up to w_max
            break
        if shifts == MAX_SHIFTS or r == 0.0:  # no guarantee beyond this shift
            depth = 0.0
            break
        step, r_prev = r, r
        w += step
    allv = np.concatenate(found)
    allv = np.concatenate([allv, allv.conj()])  # J is real: the spectrum is symmetric
    allv = np.where(np.abs(allv.imag) <= IMAG_TOL * np.maximum(1.0, np.abs(allv)),
                    allv.real, allv)
    allv = sort_by_real(allv)
    # overlapping discs find the same eigenvalue twice: keep the first of each cluster
    close = np.abs(allv[:, None] - allv[None, :]) <= 1e-9 * np.maximum(1.0, np.abs(allv))[:, None]
    duplicate = np.tril(close, k=-1).any(axis=1)
    return allv[~duplicate], depth, shifts


def _overlap_depth(r1: float, r2: float, d: float) -> float:
    """Largest delta such that every point w - i*y, 0 <= w <= d, 0 <= y <= delta, lies in
    the disc of radius r1 at 0 or the disc of radius r2 at d (the band between shifts).
    The height of disc 1 decreases on [0, d], that of disc 2 increases: the lowest point of
    their upper envelope is where the circles cross, or an end of the interval."""
    if r1 + r2 <= d:
        return 0.0
    w = min(max((r1**2 - r2**2 + d**2) / (2.0 * d), 0.0), d)
    return float(max(np.sqrt(max(r1**2 - w**2, 0.0)), np.sqrt(max(r2**2 - (d - w)**2, 0.0))))


def _arpack(Jc: Array, k: int, sigma: complex, tol: float = 0.0) -> tuple[Array, bool]:
    """The k eigenvalues of Jc nearest sigma, by ARPACK on (Jc - sigma)^-1, and whether
    all k converged. The LU factors are applied through LAPACK directly: scipy's own
    operator re-checks its input on every application, which costs more than the solve
    itself at n ~ 100-1000."""
    import scipy.sparse.linalg as spla  # here: a small system's command needs no ARPACK

    n = Jc.shape[0]
    lu, piv, info = lapack.zgetrf(Jc - sigma * np.eye(n))
    if info != 0:  # sigma is an eigenvalue to working precision: move it off a little
        sigma = sigma + 1e-7 * max(1.0, abs(sigma)) * (1 + 1j)
        lu, piv, info = lapack.zgetrf(Jc - sigma * np.eye(n))
    op = spla.LinearOperator((n, n), matvec=lambda b: lapack.zgetrs(lu, piv, b)[0],
                             dtype=complex)
    # ncv = 3k: fewer restarts when the k-th and (k+1)-th nearest are nearly as far
    ncv = min(n - 1, max(3 * k, 20))
    try:
        return spla.eigs(Jc, k=k, sigma=sigma, OPinv=op, ncv=ncv, tol=tol,
                         return_eigenvectors=False), True
    except spla.ArpackNoConvergence as exc:  # keep what converged
        return exc.eigenvalues, False


def _skew_bound(J: Array) -> float:
    """An upper bound of ||(J - J^T)/2||_2, hence of |Im lambda| (Bendixson): the smaller
    of its 1-norm (= its inf-norm, so >= the 2-norm) and its Frobenius norm."""
    S = 0.5 * (J - J.T)
    return float(min(np.abs(S).sum(axis=0).max(), np.linalg.norm(S)))
