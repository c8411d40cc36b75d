"""What the Floquet multipliers of a periodic orbit say: which one is trivial, which ones the
mesh resolves, whether the orbit is stable, and the test functions of PD and NS.

The multipliers are the eigenvalues of the monodromy matrix condensed from the collocation
blocks of the converged orbit (no extra integration). One of them is 1 in exact
arithmetic; its distance from 1 is kept as a diagnostic of the discretisation (it grows on
stiff orbits, where the product of the interval blocks loses digits).
A stiff mode that the mesh does not resolve (a constraint mode at -1e6 1/s, say) gives a
spurious multiplier near +-1 that the collocation's stability function predicts
(collocation.py): prod_j R(lam T h_j) for the eigenvalues lam of the orbit's mean f_x.
Each such prediction claims the computed multiplier nearest it, which is marked
unresolved; the orbit is stable when all the resolved ones but the trivial one lie inside
the unit circle and every unresolved mode decays (Re lam < 0), and only the resolved ones
enter the PD and NS tests.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Optional

import numpy as np
from scipy.optimize import linear_sum_assignment

from .eigen import IMAG_TOL

if TYPE_CHECKING:
    from .collocation import Collocation

Array = np.ndarray
# A multiplier within this many times the trivial multiplier's error of the unit circle (and
# within NEUTRAL_FLOOR, whatever that error) is on it as far as the discretisation can tell.
NEUTRAL_FACTOR = 10.0
NEUTRAL_FLOOR = 100 * np.finfo(float).eps


def split_trivial(multipliers: Array) -> tuple[complex, Array]:
    """The multiplier nearest 1 (the trivial one, along the orbit) and the others."""
    k = int(np.argmin(np.abs(multipliers - 1.0)))
    return complex(multipliers[k]), np.delete(multipliers, k)


def is_stable_cycle(multipliers: Array) -> bool:
    """All multipliers but the trivial one inside the unit circle by more than their error,
    which the trivial one's distance from 1 measures (NEUTRAL_FACTOR times it, at least
    NEUTRAL_FLOOR): a second multiplier on the circle to that error, as every orbit of a
    vertical family has (a linear centre's), leaves the orbit neutral, so not stable."""
    trivial, others = split_trivial(multipliers)
    margin = max(NEUTRAL_FACTOR * abs(trivial - 1.0), NEUTRAL_FLOOR)
    return bool(np.all(np.abs(others) < 1.0 - margin))


def _nonreal(mu: Array) -> Array:
    # the real multipliers of a real monodromy matrix come out of LAPACK with Im exactly 0
    return np.abs(mu.imag) > IMAG_TOL * np.maximum(1.0, np.abs(mu))


def pd_test(multipliers: Array) -> float:
    """Zero when a multiplier is -1, of one sign on either side; each factor has modulus
    <= 1, so the product neither overflows nor is swamped by large multipliers."""
    return float(np.prod((1.0 + multipliers) / (1.0 + np.abs(multipliers))).real)


def ns_count(multipliers: Array) -> int:
    """Non-real multipliers outside the unit circle."""
    return int(np.count_nonzero(_nonreal(multipliers) & (np.abs(multipliers) > 1.0)))


def ns_pair(mu_a: Array, mu_b: Array) -> Optional[tuple[complex, complex]]:
    """A non-real multiplier (Im > 0) of b whose nearest multiplier of a is non-real and on
    the other side of the unit circle."""
    for m_b in mu_b[_nonreal(mu_b) & (mu_b.imag > 0)]:
        m_a = mu_a[np.argmin(np.abs(mu_a - m_b))]
        if _nonreal(np.array([m_a]))[0] and (abs(m_a) - 1.0) * (abs(m_b) - 1.0) < 0:
            return complex(m_a), complex(m_b)
    return None


def critical_multiplier(label: str, multipliers: Array) -> complex:
    """The multiplier on the unit circle at a located LPC, PD or NS."""
    if label == "LPC":  # the second multiplier at 1, besides the trivial one
        others = split_trivial(multipliers)[1]
        return complex(others[np.argmin(np.abs(others - 1.0))])
    if label == "PD":
        return complex(multipliers[np.argmin(np.abs(multipliers + 1.0))])
    # NS: the non-real multiplier (Im > 0) nearest the unit circle
    cand = multipliers[_nonreal(multipliers) & (multipliers.imag > 0)]
    return complex(cand[np.argmin(np.abs(np.abs(cand) - 1.0))]) if cand.size else complex(np.nan)


def unresolved_modes(coll: Collocation, mean_jacobian: Array, period: float,
                     tol: float) -> tuple[Array, Array]:
    """The eigenvalues lam of the orbit's mean f_x whose multiplier the mesh gets wrong by
    more than tol, and what it makes of them: prod_j R(lam T h_j) instead of exp(lam T)
    (for a stiff mode ~ (+-1)^ntst instead of ~ 0)."""
    lam = np.linalg.eigvals(mean_jacobian)
    discrete = coll.discrete_multipliers(lam, period)
    with np.errstate(over="ignore", under="ignore"):
        wrong = ~(np.abs(discrete - np.exp(lam * period)) <= tol)
    return lam[wrong], discrete[wrong]


def resolution(multipliers: Array, spurious: Array) -> Array:
    """resolved[k]: False for the computed multipliers that the spurious predictions
    account for, each prediction taking one (the assignment of least total distance);
    the trivial multiplier (nearest 1) is never taken."""
    resolved = np.ones(len(multipliers), dtype=bool)
    if spurious.size == 0 or len(multipliers) < 2:
        return resolved
    others = np.delete(np.arange(len(multipliers)), np.argmin(np.abs(multipliers - 1.0)))
    _, taken = linear_sum_assignment(np.abs(spurious[:, None] - multipliers[None, others]))
    resolved[others[taken]] = False
    return resolved
