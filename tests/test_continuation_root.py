"""`continuation.events.bracketed_root`, the locator of special points on a branch segment,
against scipy.optimize.brentq (the same algorithm, Brent 1973): the same root and the same
number of evaluations on smooth, steep, flat and non-smooth functions, at the tolerances the
continuation uses. The two are the same sequence of floating-point operations, so the roots
are asserted equal, not close; a root nearer an end than the tolerance and a bracket without
a sign change are checked too."""
from __future__ import annotations

from typing import Callable

import numpy as np
import pytest
from scipy.optimize import brentq

from continuation.events import bracketed_root

EPS4 = 4 * np.finfo(float).eps
CASES: dict[str, tuple[Callable[[float], float], float, float]] = {
    "cubic": (lambda x: x ** 3 - 2 * x - 5, 2.0, 3.0),
    "steep": (lambda x: np.tanh(100 * (x - 0.3)), 0.0, 1.0),
    "exponential": (lambda x: np.exp(x) - 10, 0.0, 5.0),
    "fixed point of cos": (lambda x: np.cos(x) - x, 0.0, 1.0),
    "tiny slope": (lambda x: 1e-12 * (x - 0.7), 0.0, 1.0),
    "Hopf-like test function": (lambda s: -0.3 * (s - 0.01234) + 0.5 * (s - 0.01234) ** 2,
                                0.0, 0.05),
    "square-root cusp": (lambda x: np.sign(x - 0.6) * np.sqrt(abs(x - 0.6)), 0.0, 1.0),
    "triple root": (lambda x: (x - 0.4) ** 3, 0.0, 1.0),
}


def counted(f: Callable[[float], float]) -> tuple[Callable[[float], float], list[int]]:
    calls = [0]

    def g(x: float) -> float:
        calls[0] += 1
        return f(x)
    return g, calls


@pytest.mark.parametrize("xtol", [1e-12, 1e-6])
@pytest.mark.parametrize("name", list(CASES))
def test_the_same_root_in_the_same_evaluations_as_brentq(name: str, xtol: float) -> None:
    f, a, b = CASES[name]
    ours, n_ours = counted(f)
    theirs, n_theirs = counted(f)
    root = bracketed_root(ours, a, b, xtol, EPS4, maxiter=150)
    expected = brentq(theirs, a, b, xtol=xtol, rtol=EPS4, maxiter=150)
    assert root == expected
    assert n_ours == n_theirs


def test_a_root_closer_to_an_end_than_the_tolerance() -> None:
    """Steps of at least the tolerance still bracket it: found to xtol."""
    root = bracketed_root(lambda x: x - 1e-14, 0.0, 1.0, 1e-12)
    assert abs(root - 1e-14) <= 1e-12


def test_an_end_that_is_a_root_is_returned_at_once() -> None:
    f, calls = counted(lambda x: x - 2.0)
    assert bracketed_root(f, 2.0, 5.0, 1e-12) == 2.0 and calls == [2]


def test_no_sign_change_is_an_error_naming_both_ends() -> None:
    with pytest.raises(ValueError, match=r"f\(0\) = 1 and f\(1\) = 2 have the same sign"):
        bracketed_root(lambda x: 1.0 + x, 0.0, 1.0, 1e-12)


def test_too_few_evaluations_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="no root to 1e-12"):
        bracketed_root(lambda x: (x - 0.4) ** 3, 0.0, 1.0, 1e-12, maxiter=10)
