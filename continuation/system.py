"""The model seen by continuation: a `System` and its extension by one free parameter.

`System` is the protocol every model implements (the harness wraps an FMU in it);
`FunctionSystem` wraps plain Python functions. `ExtendedSystem` fixes all parameters but
one, exposes H(u) = f(x, p(lam)) on u = (x, lam), supplies finite-difference Jacobians
when the system has none, counts evaluations, and turns exceptions and non-finite values
from the model into `EvaluationError` so that the continuation can shrink its step.
"""
from __future__ import annotations

from typing import Callable, Optional, Protocol, Sequence, runtime_checkable

import numpy as np

Array = np.ndarray

# Central differences: truncation error ~ h^2 |f'''| / 6, rounding error ~ eps |f| / h.
# They balance at h ~ eps^(1/3), which gives Jacobian entries accurate to ~ eps^(2/3)
# (about 4e-11 relative) for smooth f; the step scales with |x_i| so that it stays
# relative for large states and absolute (cbrt(eps) ~ 6e-6) for states near zero.
FD_STEP = np.cbrt(np.finfo(float).eps)


@runtime_checkable
class System(Protocol):
    """A dynamical model x' = f(x, p) with named states and parameters.

    `p` is always the full 1-D parameter vector named by `parameter_names`. A system may
    also provide `jac_x(x, p) -> (n, n)` and `jac_p(x, p) -> (n, len(p))`; continuation
    uses them when present and finite differences of `f` otherwise; and `f_many(X, p) ->
    (m, n)`, f at the m rows of X in one call (a model behind a process boundary answers a
    batch in one round trip), else f row by row. A system whose jac_x
    is inexact says how inexact by the attributes `jacobian_relative_error` (of each entry,
    relative to itself: a finite-difference step) and `jacobian_noise` (an (n, n) matrix of
    absolute errors, measured); the stability of each point is judged against them.
    """

    n: int
    state_names: Sequence[str]
    parameter_names: Sequence[str]

    def f(self, x: Array, p: Array) -> Array: ...


class FunctionSystem:
    """A `System` made of plain functions f(x, p) and, optionally, its Jacobians."""

    def __init__(
        self,
        f: Callable[[Array, Array], Array],
        n: int,
        parameter_names: Sequence[str],
        state_names: Optional[Sequence[str]] = None,
        jac_x: Optional[Callable[[Array, Array], Array]] = None,
        jac_p: Optional[Callable[[Array, Array], Array]] = None,
    ) -> None:
        self.n = int(n)
        self.parameter_names = list(parameter_names)
        self.state_names = list(state_names) if state_names is not None else [
            f"x{i}" for i in range(self.n)]
        if len(self.state_names) != self.n:
            raise ValueError(f"{len(self.state_names)} state names for n = {self.n}")
        self._f = f
        # Only expose the optional methods that exist, so hasattr() tells the truth.
        if jac_x is not None:
            self.jac_x = jac_x
        if jac_p is not None:
            self.jac_p = jac_p

    def f(self, x: Array, p: Array) -> Array:
        return self._f(x, p)


class EvaluationError(RuntimeError):
    """The model raised, or returned a non-finite or mis-shaped value."""


def parameter_index(system: System, parameter: str | int) -> int:
    """Index of the continuation parameter, given by name or by index."""
    names = list(system.parameter_names)
    if isinstance(parameter, str):
        if parameter not in names:
            raise ValueError(f"unknown parameter {parameter!r}; the system has {names}")
        return names.index(parameter)
    if not 0 <= int(parameter) < len(names):
        raise ValueError(f"parameter index {parameter} out of range for {names}")
    return int(parameter)


class ExtendedSystem:
    """H(u) = f(x, p) with u = (x, lam) and lam = p[index]; the other parameters fixed."""

    def __init__(self, system: System, p0: Array, index: int) -> None:
        self.system = system
        self.n = int(system.n)
        self.p0 = np.array(p0, dtype=float)
        self.index = index
        self.nfev = 0
        self.njev = 0
        self.has_jac_x = callable(getattr(system, "jac_x", None))
        self._has_jac_p = callable(getattr(system, "jac_p", None))
        # the last f_x, by its (x, p): the defining systems of Hopf curves ask for f_x v and
        # f_x w at one point, and an FMU's Jacobian costs tens of f (19 ms on the gear)
        self._last_jacobian: Optional[tuple[bytes, Array]] = None

    def params(self, lam: float) -> Array:
        p = self.p0.copy()
        p[self.index] = lam
        return p

    def _call(self, what: str, fun: Callable, x: Array, p: Array, shape: tuple) -> Array:
        try:
            value = np.asarray(fun(x, p), dtype=float)
        except Exception as exc:  # any model failure is a failed evaluation, by design
            raise EvaluationError(
                f"{what} raised {type(exc).__name__}: {exc} at p = {p[self.index]:.10g}"
            ) from exc
        if value.shape != shape:
            raise EvaluationError(f"{what} returned shape {value.shape}, expected {shape}")
        if not np.all(np.isfinite(value)):
            raise EvaluationError(f"{what} returned non-finite values at p = {p[self.index]:.10g}")
        return value

    def f_at(self, x: Array, p: Array) -> Array:
        """f(x, p) at a full parameter vector, counted and checked."""
        self.nfev += 1
        return self._call("f", self.system.f, x, p, (self.n,))

    def f_many(self, X: Array, lam: float) -> Array:
        """f(x, p(lam)) at each row of X, counted and checked; one call of the system's
        f_many where it has one."""
        X = np.asarray(X, dtype=float).reshape(-1, self.n)
        fun = getattr(self.system, "f_many", None)
        if not callable(fun):
            return np.array([self.f(x, lam) for x in X]).reshape(-1, self.n)
        self.nfev += len(X)
        return self._call("f_many", fun, X, self.params(lam), X.shape)

    def jac_x_at(self, x: Array, p: Array) -> Array:
        """f_x(x, p): the system's own, or central differences of f; computed once for
        repeated requests at the same (x, p) (read-only: the caller copies to change it)."""
        key = np.asarray(x, dtype=float).tobytes() + np.asarray(p, dtype=float).tobytes()
        if self._last_jacobian is not None and self._last_jacobian[0] == key:
            return self._last_jacobian[1]
        J = np.array(self._jac_x_at(x, p))  # our own copy: a system may reuse its buffer
        J.flags.writeable = False
        self._last_jacobian = (key, J)
        return J

    def _jac_x_at(self, x: Array, p: Array) -> Array:
        self.njev += 1
        if self.has_jac_x:
            return self._call("jac_x", self.system.jac_x, x, p, (self.n, self.n))
        J = np.empty((self.n, self.n))
        for i in range(self.n):
            xp, xm = x.copy(), x.copy()
            h = FD_STEP * max(1.0, abs(x[i]))
            xp[i] += h
            xm[i] -= h
            # divide by the representable step, not by 2h
            J[:, i] = (self.f_at(xp, p) - self.f_at(xm, p)) / (xp[i] - xm[i])
        return J

    def f(self, x: Array, lam: float) -> Array:
        """f(x, p(lam)), counted and checked."""
        return self.f_at(x, self.params(lam))

    def H(self, u: Array) -> Array:
        return self.f(u[:-1], u[-1])

    def jac_x(self, x: Array, lam: float) -> Array:
        return self.jac_x_at(x, self.params(lam))

    @property
    def has_jac_p(self) -> bool:
        return self._has_jac_p

    def jac_p_at(self, x: Array, p: Array) -> Array:
        """The system's own f_p(x, p), (n, len(p)), at a full parameter vector, checked
        (only for a system with jac_p: see `has_jac_p`)."""
        return self._call("jac_p", self.system.jac_p, x, p, (self.n, len(p)))

    def jac_lam(self, x: Array, lam: float) -> Array:
        if self._has_jac_p:
            return self.jac_p_at(x, self.params(lam))[:, self.index]
        h = FD_STEP * max(1.0, abs(lam))
        hi, lo = lam + h, lam - h
        return (self.f(x, hi) - self.f(x, lo)) / (hi - lo)

    def jacobian_relative_error(self) -> float:
        """How far the entries of `jac_x` may be off, relative to themselves: the system's
        own `jacobian_relative_error` (an FMU's finite-difference step, say) if it has one,
        else that of the central differences above (eps^(2/3)), or 0 for the system's own
        jac_x (taken as exact)."""
        rel = getattr(self.system, "jacobian_relative_error", None)
        if rel is None:
            rel = 0.0 if self.has_jac_x else FD_STEP**2
        return float(rel)

    def H_u(self, u: Array) -> Array:
        """The n x (n+1) Jacobian [f_x | f_lam] at u."""
        x, lam = u[:-1], u[-1]
        return np.hstack([self.jac_x(x, lam), self.jac_lam(x, lam)[:, None]])
