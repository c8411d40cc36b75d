"""The result of a periodic-orbit continuation: `CycleBranch`, a family of orbits
(`CyclePoint`) with its special points (`CycleSpecialPoint`), and its fmubif.cycles/1
document (cycles.json).

Per point the document holds the parameter, the period, the amplitude, maximum and minimum
of each state (by name), the Floquet multipliers as [re, im] with which of them the mesh
resolves, the stability and the label; orbit profiles only when asked; the checkpoint of a
family that can go on (`periodic.resume_cycles`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from .documents import check_schema, jsonable

Array = np.ndarray
SCHEMA = "fmubif.cycles/1"


@dataclass
class CyclePoint:
    """One periodic orbit of the family.

    amplitude[i] is (max - min) / 2 of state i over the orbit (of the collocation
    polynomial itself, not of samples): the radius for a circle, the half peak-to-peak
    swing for the shimmy angle; maximum and minimum are those extremes. At an HB point the
    orbit is the equilibrium itself: amplitude 0, period 2 pi / omega, multipliers
    exp(T lambda_i). resolved[k] says whether multiplier k is resolved by the mesh (False:
    the spurious multiplier of a stiff mode); `stable` is judged on the resolved ones (and
    on the decay of the unresolved modes).
    `profile` holds the orbit at the scaled times `times` (in [0, 1]; multiply by
    `period` for time), when profiles are stored.
    """

    p: float
    period: float
    amplitude: Array
    multipliers: Array
    stable: bool
    label: Optional[str] = None
    times: Optional[Array] = None
    profile: Optional[Array] = None
    trivial_multiplier_error: Optional[float] = None
    maximum: Optional[Array] = None
    minimum: Optional[Array] = None
    resolved: Optional[Array] = None


@dataclass
class CycleSpecialPoint:
    """A located LPC, PD or NS, or an HB where the family starts or ends; `index` is its
    place in points; `multiplier` is the critical one (1, -1, or e^(i theta))."""

    label: str
    p: float
    period: float
    amplitude: Array
    multiplier: Optional[complex] = None
    index: Optional[int] = None


@dataclass
class CycleBranch:
    """A family of periodic orbits in `parameter`, the other parameters fixed at `fixed`.

    Point labels: HB (the Hopf point the family starts from, or ends at where its amplitude
    returns to zero), EP (a start orbit), LPC, PD, NS (located special points, also listed
    in `special`), UZ (the last point, on a bound or at the point budget), MX (the last
    point when the corrector failed).

    `success` is False when the family ended other than at a bound, a Hopf point or the
    point budget (corrector failure: last label MX, or no start); `message` says why.
    `diagnostics` holds counts, seconds, the discretisation, the worst trivial-multiplier
    error and `end` (hopf, bound, budget, failure, start). `checkpoint` is the state after
    the last regular point while the family can go on (interrupted, or out of points;
    `resume_cycles` continues from it), None once it has ended.
    """

    parameter: str
    fixed: dict[str, float]
    state_names: list[str]
    points: list[CyclePoint] = field(default_factory=list)
    special: list[CycleSpecialPoint] = field(default_factory=list)
    success: bool = True
    message: str = ""
    diagnostics: dict[str, Any] = field(default_factory=dict)
    checkpoint: Optional[dict[str, Any]] = None

    @property
    def p(self) -> Array:
        return np.array([pt.p for pt in self.points])

    @property
    def period(self) -> Array:
        return np.array([pt.period for pt in self.points])

    @property
    def amplitude(self) -> Array:
        return np.array([pt.amplitude for pt in self.points]).reshape(len(self.points), -1)

    @property
    def stable(self) -> Array:
        return np.array([pt.stable for pt in self.points], dtype=bool)

    def special_of(self, label: str) -> list[CycleSpecialPoint]:
        return [sp for sp in self.special if sp.label == label]

    def _by_state(self, values: Array) -> dict[str, float]:
        return {name: float(v) for name, v in zip(self.state_names, values)}

    def _of_states(self, values: dict[str, float]) -> Array:
        return np.array([values[name] for name in self.state_names], dtype=float)

    def to_dict(self, profiles: bool = False) -> dict:
        """The cycles.json document: per point amplitude, max and min by state, the
        multipliers and which are resolved; orbit profiles only when asked (they are
        large); the checkpoint while the family can go on."""
        points = []
        for pt in self.points:
            d = {"p": float(pt.p), "period": float(pt.period),
                 "amplitude": self._by_state(pt.amplitude),
                 "max": self._by_state(pt.maximum), "min": self._by_state(pt.minimum),
                 "multipliers": [[float(m.real), float(m.imag)] for m in pt.multipliers],
                 "resolved": [bool(r) for r in pt.resolved],
                 "stable": bool(pt.stable), "label": pt.label}
            if profiles and pt.profile is not None:
                d["profile"] = {"s": [float(s) for s in pt.times],
                                "x": np.asarray(pt.profile, float).tolist()}
            points.append(d)
        doc = {
            "schema": SCHEMA,
            "parameter": self.parameter,
            "fixed": {k: float(v) for k, v in self.fixed.items()},
            "state_names": list(self.state_names),
            "points": points,
            "special": [{
                "label": sp.label, "p": float(sp.p), "period": float(sp.period),
                "amplitude": self._by_state(sp.amplitude),
                "multiplier": (None if sp.multiplier is None
                               else [float(sp.multiplier.real), float(sp.multiplier.imag)]),
            } for sp in self.special],
            "diagnostics": {"success": self.success, "message": self.message,
                            **jsonable(self.diagnostics)},
        }
        if self.checkpoint is not None:
            doc["checkpoint"] = _listed(self.checkpoint)
        return doc

    @classmethod
    def from_dict(cls, d: dict) -> "CycleBranch":
        """Read a cycles.json document back; the schema string is checked."""
        check_schema(d, SCHEMA)
        branch = cls(parameter=d["parameter"], fixed=dict(d.get("fixed", {})),
                     state_names=list(d["state_names"]), checkpoint=d.get("checkpoint"))
        for q in d["points"]:
            prof = q.get("profile")
            branch.points.append(CyclePoint(
                p=float(q["p"]), period=float(q["period"]),
                amplitude=branch._of_states(q["amplitude"]),
                multipliers=np.array([complex(re, im) for re, im in q["multipliers"]],
                                     dtype=complex),
                stable=bool(q["stable"]), label=q.get("label"),
                times=None if prof is None else np.asarray(prof["s"], float),
                profile=None if prof is None else np.asarray(prof["x"], float),
                maximum=branch._of_states(q["max"]), minimum=branch._of_states(q["min"]),
                resolved=np.array(q["resolved"], dtype=bool)))
        for s in d.get("special", []):
            m = s.get("multiplier")
            sp = CycleSpecialPoint(label=s["label"], p=float(s["p"]), period=float(s["period"]),
                                   amplitude=branch._of_states(s["amplitude"]),
                                   multiplier=None if m is None else complex(m[0], m[1]))
            # the index is not stored; it is where the point with that label and p sits
            matches = [i for i, pt in enumerate(branch.points)
                       if pt.label == sp.label and pt.p == sp.p]
            sp.index = matches[0] if matches else None
            branch.special.append(sp)
        diag = dict(d.get("diagnostics") or {})
        branch.success = bool(diag.pop("success", True))
        branch.message = str(diag.pop("message", ""))
        branch.diagnostics = diag
        return branch


def _listed(value: Any) -> Any:
    """The checkpoint with its arrays as lists (of the same floats)."""
    if isinstance(value, dict):
        return {k: _listed(v) for k, v in value.items()}
    return value.tolist() if isinstance(value, np.ndarray) else value
