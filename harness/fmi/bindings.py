"""How a continuation parameter reaches the FMU: input, tunable or fixed parameter, pinned state.

The kind follows from the model description (causality, variability, whether the variable
is a continuous state) and can be overridden where the standard allows another route:
a tunable parameter may be bound as 'fixed' (reset and re-initialise instead of an Event
Mode round trip). A pinned state leaves the state vector; its value is imposed from p, as
the paper imposed the runway velocity by overwriting its state.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Literal, Mapping, Optional, Sequence

import numpy as np

from ..errors import BindingError, SlowBindingWarning, closest_names, with_article
from .fmu import FmuModel

Kind = Literal["input", "tunable", "fixed", "state"]
KINDS: tuple[str, ...] = ("input", "tunable", "fixed", "state")
# Overrides the standard permits: natural kind -> kinds it may be bound as.
_ALLOWED = {"input": {"input"}, "tunable": {"tunable", "fixed"}, "fixed": {"fixed"},
            "state": {"state"}}


@dataclass(frozen=True)
class Binding:
    """One continuation parameter: its variable, how it is set, its nominal value and the
    range its model description declares (min, max; infinite where it declares none)."""

    name: str
    kind: Kind
    value_reference: int
    nominal: float
    state_index: Optional[int] = None  # index in the FMU's state vector, for kind 'state'
    lower: float = -math.inf
    upper: float = math.inf


def resolve_bindings(
    model: FmuModel, names: Sequence[str], kinds: Optional[Mapping[str, str]] = None
) -> list[Binding]:
    """Bindings of the parameters `names`, in order; `kinds` overrides the automatic choice."""
    kinds = dict(kinds or {})
    names = list(names)
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise BindingError(model.path, f"parameter named more than once in {names}",
                           variable=duplicates[0])
    for name in kinds:
        if name not in names:
            hint = closest_names(name, names)
            raise BindingError(model.path, f"binding override for a name that is not a parameter "
                               f"(parameters: {names}" + (f"; did you mean {hint[0]!r}?)" if hint else ")"),
                               variable=name)
    bindings = []
    for name in names:
        natural = model.kind(name)
        kind = kinds.get(name, natural)
        if kind not in KINDS:
            raise BindingError(model.path, f"unknown binding kind {kind!r} (one of {', '.join(KINDS)})",
                               variable=name)
        if kind not in _ALLOWED[natural]:
            raise BindingError(model.path, f"{with_article(natural)} cannot be bound as {kind!r} "
                               f"(allowed: {', '.join(sorted(_ALLOWED[natural]))})", variable=name)
        if kind == "fixed":
            warnings.warn(SlowBindingWarning(
                f"{model.path}: parameter {name!r} is bound as a fixed parameter: every change "
                "resets and re-initialises the FMU, which is slow"), stacklevel=3)
        var = model.variable(name)
        lower, upper = declared_range(var)
        bindings.append(Binding(
            name=name, kind=kind, value_reference=var.valueReference, nominal=model.nominal(name),
            state_index=model.state_names.index(name) if kind == "state" else None,
            lower=lower, upper=upper))
    return bindings


def push(model: FmuModel, bindings: Sequence[Binding], p: np.ndarray, changed: np.ndarray) -> None:
    """Send the changed parameter values (not pinned states) to the FMU, one route per kind."""
    for kind, setter in (("input", model.set_inputs), ("tunable", model.set_tunable),
                         ("fixed", model.set_fixed)):
        chosen = [i for i, b in enumerate(bindings) if b.kind == kind and changed[i]]
        if chosen:
            setter([bindings[i].name for i in chosen], [float(p[i]) for i in chosen])


def declared_range(var: Any) -> tuple[float, float]:
    """The min and max a model variable declares (on itself, else on its type; checked real
    numbers when the FMU was read), infinite where it declares none."""
    def bound(attribute: str, default: float) -> float:
        text = getattr(var, attribute, None)
        if text is None:
            text = getattr(var.declaredType, attribute, None) if var.declaredType else None
        return default if text is None else float(text)
    return bound("min", -math.inf), bound("max", math.inf)
