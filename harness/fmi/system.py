"""`FmuSystem`: an FMU as the `System` f(x, p) of `continuation/`.

f(x, p) pushes the parameter values that changed since the last call (each by its binding:
input, tunable, fixed, pinned state), sets the continuous states and reads the derivatives;
time does not advance. Jacobians come from fmi2GetDirectionalDerivative when the FMU
provides it, else from finite differences with steps scaled by the states' nominal values;
these step the columns that no derivative depends on together, by the dependencies that the
model structure declares. f and the Jacobians make their FMI calls in compiled loops
(`harness.fmi.fastcall`: one call from Python for a whole Jacobian) when the library is there,
else from Python; both take the same steps and differences, so they give the same numbers.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Callable, Literal, Mapping, Optional, Sequence

import numpy as np

from ..errors import FmuError, NonFiniteError
from . import fastcall
from .bindings import Binding, declared_range, push, resolve_bindings
from .fmu import FmuModel

Array = np.ndarray
_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class JacobianOptions:
    """How jac_x and jac_p are computed.

    method: 'auto' (directional derivatives if the FMU provides them, else forward
        differences), 'directional', 'forward' or 'central'.
    rel_step: relative finite-difference step; the step of variable i is
        rel_step * max(|v_i|, nominal_i). Default sqrt(eps) for forward differences (error
        ~ sqrt(eps)), cbrt(eps) for central ones (error ~ eps^(2/3)).
    parameter_method: finite differences for the parameter columns that no directional
        derivative covers (tunable and fixed parameters): 'central' or 'forward'.
    column_groups: finite differences of jac_x step several states at once where the model
        structure says that no derivative depends on two of them (one evaluation per group of
        columns instead of one per column; the same Jacobian). False: one state at a time.
    compiled: make the FMI calls of f and the Jacobians in the compiled loops of
        `harness.fmi.fastcall` when its library is there. False: every call from Python.
    """

    method: Literal["auto", "directional", "forward", "central"] = "auto"
    rel_step: Optional[float] = None
    parameter_method: Literal["forward", "central"] = "central"
    column_groups: bool = True
    compiled: bool = True


def _fd_step(kind: str, rel_step: Optional[float]) -> float:
    if rel_step is not None:
        return rel_step
    return np.sqrt(_EPS) if kind == "forward" else np.cbrt(_EPS)


@dataclass(frozen=True)
class ColumnGroups:
    """The columns of a finite-difference Jacobian that are stepped together: no row depends on
    two columns of one group (they are structurally orthogonal), so that one evaluation per
    group gives every column, each row seeing the step of one column only.

    group[j] is the group of column j; pattern (rows x columns, boolean) the entries that may
    be nonzero."""

    group: np.ndarray
    count: int
    pattern: np.ndarray

    @classmethod
    def of(cls, pattern: np.ndarray) -> "ColumnGroups":
        """Groups of the columns of the boolean sparsity `pattern`, greedily: each column, in
        order, joins the first group with no column that shares a row with it."""
        pattern = np.asarray(pattern, dtype=bool)
        if pattern.all(axis=1).any():  # a row that depends on every column: one column per group
            group = np.arange(pattern.shape[1])
        else:  # work in proportion to the nonzeros, not to the number of columns squared
            columns_of = [np.flatnonzero(row) for row in pattern]
            rows_of = [np.flatnonzero(column) for column in pattern.T]
            group = np.full(pattern.shape[1], -1)
            for j, its_rows in enumerate(rows_of):
                taken = {group[k] for r in its_rows for k in columns_of[r]}
                group[j] = next(g for g in itertools.count() if g not in taken)
        return cls(group, int(group.max(initial=-1)) + 1, pattern)


class FmuSystem:
    """The FMU behind `model` as x' = f(x, p), p = values of `parameters` in that order.

    `kinds` overrides the automatic binding of a parameter (see `harness.fmi.bindings`).
    A parameter bound to a state ('pinned') leaves x: `n` counts the free states only.
    `counters` (shared with the model) counts f, Jacobian and FMI calls. `column_groups` are
    jac_x's finite-difference groups; `call_path` says whether the compiled loops make the FMI
    calls, or why Python does.
    """

    def __init__(
        self,
        model: FmuModel,
        parameters: Sequence[str] = (),
        kinds: Optional[Mapping[str, str]] = None,
        jacobian: JacobianOptions = JacobianOptions(),
    ) -> None:
        self.model = model
        self.bindings: list[Binding] = resolve_bindings(model, parameters, kinds)
        self.parameter_names: list[str] = [b.name for b in self.bindings]
        pinned = {b.state_index for b in self.bindings if b.kind == "state"}
        self._free = np.array([i for i in range(model.n_states) if i not in pinned], dtype=np.intp)
        self._pinned = bool(pinned)  # else f skips indexing by _free (microseconds per call)
        self.n = len(self._free)
        if self.n == 0:
            what = (f"all of its {model.n_states} continuous states are pinned by the parameters"
                    if model.n_states else "it has no continuous states (no <Derivatives>)")
            raise FmuError(model.path, f"nothing to settle or continue: {what}")
        self.state_names: list[str] = [model.state_names[i] for i in self._free]
        self.nominals: Array = model.nominals[self._free]
        # the free states' declared min and max, within which jac_x's differences and the
        # noise probes step (an FMU may refuse a state beyond them, as a concentration below 0)
        ranges = np.array([declared_range(model.variables[name]) for name in self.state_names])
        self.state_bounds: tuple[Array, Array] = (ranges[:, 0], ranges[:, 1])
        self.counters = model.counters
        self.jacobian = jacobian
        method = jacobian.method
        if method == "auto":
            method = "directional" if model.provides_directional_derivative else "forward"
        if method == "directional" and not model.provides_directional_derivative:
            raise FmuError(model.path, "Jacobian method 'directional' asked for, but the FMU does "
                           "not provide directional derivatives (providesDirectionalDerivative)")
        self.jacobian_method: str = method
        # the relative error of jac_x's entries, against which continuation judges the
        # eigenvalues: a forward difference errs by about its relative step, a central one
        # by its square; directional derivatives are exact (up to the FMU's measured noise)
        step = _fd_step(method, jacobian.rel_step) if method != "directional" else 0.0
        self.jacobian_relative_error: float = step if method == "forward" else step**2
        self._free_der_vrs = [model.derivative_vrs[i] for i in self._free]
        self._free_state_vrs = [model.state_vrs[i] for i in self._free]
        self.column_groups: ColumnGroups = self._state_column_groups()
        self._parameter_column = ColumnGroups.of(np.ones((self.n, 1), dtype=bool))  # jac_p's, one by one
        self._compiled = fastcall.compiled_calls(model, self._free) if jacobian.compiled else None
        # how f and the Jacobians reach the FMU, for reports and benchmarks
        self.call_path: str = ("compiled loops (harness.fastcall)" if self._compiled is not None
                               else "python: " + ("compiled=False" if not jacobian.compiled
                                                  else fastcall.unavailable()))
        self.p0: Array = self._current_parameters()

    def _state_column_groups(self) -> ColumnGroups:
        """jac_x's column groups by the declared dependencies of the free derivatives on the
        free states; a derivative without declared dependencies may depend on every state."""
        pattern = np.ones((self.n, self.n), dtype=bool)
        if self.jacobian.column_groups:
            column = {state: j for j, state in enumerate(self._free)}
            dependencies = self.model.state_dependencies()
            for row, state in enumerate(self._free):
                if dependencies[state] is not None:
                    pattern[row] = False
                    pattern[row, [column[d] for d in dependencies[state] if d in column]] = True
        return ColumnGroups.of(pattern)

    def _current_parameters(self) -> Array:
        """The values of the bound parameters in the FMU now (start values at first)."""
        return np.array([self.model.initial_states[b.state_index] if b.kind == "state"
                         else self.model.adopt_value(b.name) for b in self.bindings], dtype=float)

    # ---- evaluation ---------------------------------------------------------------------

    def _full_state(self, x: Array, p: Array, copy: bool = True) -> Array:
        """Push changed parameters; the full state vector of x and the pinned states (x itself
        without `copy` when no state is pinned, for a caller that only reads it)."""
        p = np.asarray(p, dtype=float).reshape(-1)
        x = np.asarray(x, dtype=float).reshape(-1)
        if p.shape != (len(self.bindings),):
            raise ValueError(f"p has {p.size} values for parameters {self.parameter_names}")
        if x.shape != (self.n,):
            raise ValueError(f"x has {x.size} values for states {self.state_names}")
        # Compare with what the FMU accepted last (not with this object's last call), so that
        # several systems on one model, or a refused value, never leave a stale parameter.
        accepted = self.model.values
        changed = [b.kind != "state" and accepted.get(b.name) != value
                   for b, value in zip(self.bindings, p.tolist())]
        if any(changed):
            push(self.model, self.bindings, p, np.array(changed))
        if not self._pinned:
            return x.copy() if copy else x
        full = np.empty(self.model.n_states)
        full[self._free] = x
        for i, b in enumerate(self.bindings):
            if b.kind == "state":
                full[b.state_index] = p[i]
        return full

    def _apply(self, x: Array, p: Array) -> Array:
        """Push changed parameters, then set the full state vector; returns it."""
        full = self._full_state(x, p)
        self.model.set_states(full)
        return full

    def _derivatives(self, x: Array, p: Array) -> Array:
        return self._evaluate(self._full_state(x, p, copy=False)[None, :], p)[0]

    def _evaluate(self, states: Array, p: Array) -> Array:
        """The free states' derivatives at each row of `states` (full state vectors), the FMU
        left at the last; NonFiniteError for the first row with a non-finite derivative."""
        if self._compiled is not None:
            dx, bad = self._compiled.derivatives(states)
        else:
            dx = np.array([self._python_derivatives(full) for full in states])
            finite = np.isfinite(dx[:, self._free]).all(axis=1)
            bad = None if finite.all() else int(np.argmin(finite))
        if self._pinned:
            dx = dx[:, self._free]
        if bad is not None:
            self._non_finite(dx[bad], self.state_names, "derivatives", states[bad, self._free], p)
        self.model.remember_good_states(states[-1])
        return dx

    def _python_derivatives(self, full: Array) -> Array:
        """The derivatives at the full state vector `full`, through fmpy."""
        self.model.set_states(full)
        return self.model.get_derivatives()

    def _non_finite(self, values: Array, names: Sequence[str], what: str, x: Array, p: Array) -> None:
        bad = [names[i] for i in np.flatnonzero(~np.isfinite(values))]
        at = ", ".join(f"{n}={v:.6g}" for n, v in zip(self.state_names, np.asarray(x, float)))
        at += "".join(f", {n}={v:.6g}" for n, v in zip(self.parameter_names, np.asarray(p, float)))
        raise NonFiniteError(self.model.path, f"non-finite {what} {values[~np.isfinite(values)]} "
                             f"of {bad} at {at}", variable=bad[0])

    def f(self, x: Array, p: Array) -> Array:
        """dx/dt at (x, p), without advancing time."""
        self.counters.f += 1
        return self._derivatives(x, p)

    def f_many(self, X: Array, p: Array) -> Array:
        """f at each row of X, (m, n): the System's batch of evaluations, in one compiled loop
        (the parameters pushed once)."""
        X = np.asarray(X, dtype=float).reshape(-1, self.n)
        self.counters.f += len(X)
        return self._derivatives_many(X, p)

    def _derivatives_many(self, X: Array, p: Array) -> Array:
        if not len(X):
            return np.empty((0, self.n))
        states = np.repeat(self._full_state(X[0], p)[None, :], len(X), axis=0)
        states[:, self._free] = X
        return self._evaluate(states, p)

    def linearise_many(self, X: Array, p: Array) -> tuple[Array, Array, Array]:
        """f, f_x and f_p at each row of X: (m, n), (m, n, n), (m, n, len(p)), as `f`, `jac_x`
        and `jac_p` give them point by point, but f, the directional derivatives and the
        finite-difference columns of f_p in one compiled loop over all points each (a
        periodic orbit's collocation points)."""
        X = np.asarray(X, dtype=float).reshape(-1, self.n)
        p = np.asarray(p, dtype=float)
        m = len(X)
        F = self.f_many(X, p)
        A = np.empty((m, self.n, self.n))
        P = np.empty((m, self.n, p.size))
        self.counters.jac_p += m
        exact = self.model.provides_directional_derivative and self.jacobian_method == "directional"
        seeded = [i for i, b in enumerate(self.bindings) if exact and b.kind in ("input", "state")]
        if self._compiled is not None and self.jacobian_method == "directional":
            self._compiled_jacobians(X, p, seeded, A, P)
        else:
            for k, x in enumerate(X):
                A[k] = self.jac_x(x, p)
                # right after f_x at the same states: an FMU that caches its Jacobian by the
                # point (the gear) computes it once for both
                for i in seeded:
                    P[k, :, i] = self._directional([self.bindings[i].value_reference])[:, 0]
        every_row = ColumnGroups.of(np.ones((m * self.n, 1), dtype=bool))
        for i, b in enumerate(self.bindings):
            if i in seeded:
                continue

            def evaluate(values: Array, i: int = i) -> Array:
                return np.array([self._derivatives_many(X, np.concatenate([p[:i], v, p[i + 1:]]))
                                 .ravel() for v in values])

            P[:, :, i] = self._fd(evaluate, p[i:i + 1], np.array([b.nominal]),
                                  self.jacobian.parameter_method, every_row,
                                  self._range(b))[:, 0].reshape(m, self.n)
        return F, A, P

    def outputs(self, x: Array, p: Array, names: Sequence[str]) -> Array:
        """Values of the variables `names` (outputs or any other variable) at (x, p)."""
        vrs = self.model.value_references(names)
        self._apply(x, p)
        values = self.model.get_real(vrs)
        if not np.all(np.isfinite(values)):
            self._non_finite(values, list(names), "outputs", x, p)
        return values

    def start_state(self, p: Array) -> Array:
        """The free states as the FMU initialised them (after p is imposed)."""
        self._apply(self.model.initial_states[self._free], p)
        return self.model.initial_states[self._free].copy()

    def step_completed(self, x: Array, p: Array) -> bool:
        """An integrator step to x was accepted; True if the FMU then asked for (and had) an event."""
        if not self.model.needs_completed_integrator_step:
            return False
        self._apply(x, p)
        if not self.model.completed_integrator_step():
            return False
        self.model.event_update()
        return True

    def current_state(self) -> Array:
        """The free states as the FMU holds them now (after an event may have changed them)."""
        return self.model.get_states()[self._free]

    # ---- Jacobians ----------------------------------------------------------------------

    def jac_x(self, x: Array, p: Array) -> Array:
        """df/dx, (n, n): exact from directional derivatives, else finite differences."""
        self.counters.jac_x += 1
        if self.jacobian_method == "directional":
            self._apply(x, p)
            return self._directional(self._free_state_vrs)
        x = np.asarray(x, dtype=float)
        base = self._full_state(x, p)

        def evaluate(points: Array) -> Array:
            states = np.repeat(base[None, :], len(points), axis=0)
            states[:, self._free] = points
            return self._evaluate(states, p)

        return self._fd(evaluate, x, self.nominals, self.jacobian_method, self.column_groups,
                        self.state_bounds)

    def jac_p(self, x: Array, p: Array) -> Array:
        """df/dp, (n, len(p)): directional derivatives for inputs and pinned states where the
        FMU provides them (FMI 2.0 covers states and inputs only), else finite differences."""
        self.counters.jac_p += 1
        p = np.asarray(p, dtype=float)
        J = np.empty((self.n, p.size))
        exact = self.model.provides_directional_derivative and self.jacobian_method == "directional"
        for i, b in enumerate(self.bindings):
            if exact and b.kind in ("input", "state"):
                self._apply(x, p)
                J[:, i] = self._directional([b.value_reference])[:, 0]
            else:
                def evaluate(values: Array, i: int = i) -> Array:
                    return np.array([self._derivatives(x, np.concatenate([p[:i], v, p[i + 1:]]))
                                     for v in values])

                J[:, i] = self._fd(evaluate, p[i:i + 1], np.array([b.nominal]),
                                   self.jacobian.parameter_method, self._parameter_column,
                                   self._range(b))[:, 0]
        return J

    def _compiled_jacobians(self, X: Array, p: Array, seeded: list[int], A: Array,
                            P: Array) -> None:
        """Into A and P[:, :, seeded]: f_x and the exact f_p columns at every row of X in one
        compiled loop, those of a point together (an FMU that caches its Jacobian by the
        point computes it once)."""
        m = len(X)
        if not m:
            return
        self.counters.jac_x += m
        knowns = self._free_state_vrs + [self.bindings[i].value_reference for i in seeded]
        states = np.repeat(self._full_state(X[0], p)[None, :], m, axis=0)
        states[:, self._free] = X
        J = np.swapaxes(self._compiled.jacobians(states, self._free_der_vrs, knowns), 1, 2)
        if not np.all(np.isfinite(J)):
            k = int(np.argmin(np.isfinite(J).all(axis=(1, 2))))
            raise NonFiniteError(self.model.path, f"non-finite directional derivatives at point "
                                 f"{k + 1} of {m}: {J[k][~np.isfinite(J[k])]}")
        self.model.remember_good_states(states[-1])
        A[:] = J[:, :, :self.n]
        P[:, :, seeded] = J[:, :, self.n:]

    def _directional(self, knowns: list[int]) -> Array:
        """d f / d knowns[k] as column k (value references of states or inputs), at the point set."""
        if self._compiled is not None:
            J = self._compiled.directional(self._free_der_vrs, knowns).T
        else:
            J = np.column_stack([self.model.directional_derivative(self._free_der_vrs, [vr], [1.0])
                                 for vr in knowns])
        finite = np.isfinite(J).all(axis=0)
        if not finite.all():
            col = J[:, int(np.argmin(finite))]
            raise NonFiniteError(self.model.path, f"non-finite directional derivative {col}")
        return J

    @staticmethod
    def _range(b: Binding) -> tuple[Array, Array]:
        return np.array([b.lower]), np.array([b.upper])

    def _fd(self, evaluate: Callable[[Array], Array], v: Array, nominal: Array, kind: str,
            groups: ColumnGroups, bounds: Optional[tuple[Array, Array]] = None) -> Array:
        """Finite-difference Jacobian at v of `evaluate` (points as rows -> their values as
        rows), the columns of each group stepped together; step rel * max(|v_j|, nominal_j).
        The points are evaluated in the order of one column at a time (forward: v, then each
        step up; central: up and down by turns), since an FMU's inner solver may warm-start
        from its last call. Within `bounds` (lower, upper: a variable's declared range,
        which an FMU may enforce) a step that would leave them goes the other way, one-sided
        with the forward step where a central one does not fit."""
        rel = _fd_step(kind, self.jacobian.rel_step)
        h = rel * np.maximum(np.abs(v), nominal)
        if bounds is not None:
            v, h, kind = _within(v, h, kind, bounds, _fd_step("forward", self.jacobian.rel_step)
                                 * np.maximum(np.abs(v), nominal))
        columns, g = np.arange(v.size), groups.group
        # each column's rows among the points: stepped up, and the one it is differenced with
        if kind == "forward":  # v, then each group stepped up
            up, down, count = 1 + g, np.zeros_like(g), 1 + groups.count
        else:  # each group stepped up and down by turns
            up, down, count = 2 * g, 2 * g + 1, 2 * groups.count
        points = np.empty((count, v.size))
        points[:] = v
        points[up, columns] += h
        if kind == "central":
            points[down, columns] -= h
        values = evaluate(points)
        step = points[up, columns] - points[down, columns]  # the representable step
        # column j from its group's points; where a row does not depend on j, the difference
        # is another column's of the group, and the entry a structural zero
        return np.where(groups.pattern, ((values[up] - values[down]) / step[:, None]).T, 0.0)


def _within(v: Array, h: Array, kind: str, bounds: tuple[Array, Array], forward: Array
            ) -> tuple[Array, Array, str]:
    """Steps for `_fd` that stay within bounds: a central difference that would leave them
    becomes a forward one (of the forward step size, first order), and a forward step that
    would leave them is taken backwards, away from the bound it is next to."""
    lower, upper = bounds
    if kind == "central":
        if np.all((v - h >= lower) & (v + h <= upper)):
            return v, h, kind
        h, kind = forward, "forward"
    away = np.where(v + h > upper, -h, h)   # a negative step: backwards
    return v, away, kind
