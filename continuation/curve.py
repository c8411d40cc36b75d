"""Results of curve continuations in two parameters (Hopf curves, fold curves) and their
fmubif.curve/1 documents.

Both kinds share the schema: "parameters", "points" with "params", "x", "omega",
"first_lyapunov" and "label" (omega and l1 are null on fold curves), and beside them
"curve" ("HB" or "LP", the kind of point continued), "fixed", "state_names" and
"diagnostics". Fold-curve points also carry "fold_coefficient".

Hopf curves label TP a turning point of the curve in its second parameter: there a2 is
extreme along the curve (da2/ds = 0), e.g. the nose of a stability boundary in (speed,
load), the lightest load at which it exists. Neither MatCont nor AUTO has a label for it;
`Curve.turning_points` says whether each is a minimum or a maximum. Documents without TP
points read as before (the label is one more value of "label").
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from .documents import check_schema, opt_float

CURVE_SCHEMA = "fmubif.curve/1"
TURNING_POINT = "TP"  # the label of an extreme of the second parameter along a curve


@dataclass
class HopfCurvePoint:
    """A Hopf point: both free parameters, state, frequency, l1, label (EP, GH, ZH, HH,
    BT, TP, UZ, MX)."""

    params: dict[str, float]
    x: np.ndarray
    omega: float
    first_lyapunov: Optional[float]
    label: Optional[str] = None


@dataclass
class FoldCurvePoint:
    """A fold point: both free parameters, state, label (EP, CP, BT, ZH, UZ, MX) and the
    quadratic normal-form coefficient a = <w, f_xx(v, v)> / 2 with |v| = 1, <w, v> = 1
    (x = x0 + y v + ..., y' = a y^2 + ... on the centre manifold, so the sign of a follows
    the orientation of v; zero at a cusp, None at a Bogdanov-Takens point, where no w
    with <w, v> = 1 exists)."""

    params: dict[str, float]
    x: np.ndarray
    fold_coefficient: Optional[float]
    label: Optional[str] = None


@dataclass
class Curve:
    """Points in two parameters; `success`, `message` and `diagnostics` as in Branch."""

    parameters: list[str]
    fixed: dict[str, float]
    state_names: list[str]
    points: list = field(default_factory=list)
    success: bool = True
    message: str = ""
    diagnostics: dict[str, Any] = field(default_factory=dict)

    kind = ""  # "HB" or "LP": the "curve" entry of the document

    def param(self, name: str) -> np.ndarray:
        return np.array([pt.params[name] for pt in self.points])

    def special_of(self, label: str) -> list:
        return [pt for pt in self.points if pt.label == label]

    def turning_points(self) -> list[tuple[Any, str]]:
        """Each TP point with "min" or "max": the second parameter's extreme there, judged
        from the points beside it (a TP is located between two points of the curve)."""
        a2 = self.param(self.parameters[1])
        return [(pt, "min" if a2[k] <= a2[max(k - 1, 0):k + 2].min() else "max")
                for k, pt in enumerate(self.points) if pt.label == TURNING_POINT]

    def to_dict(self) -> dict:
        """The fmubif.curve/1 document."""
        return {
            "schema": CURVE_SCHEMA,
            "curve": self.kind,
            "parameters": list(self.parameters),
            "fixed": {k: float(v) for k, v in self.fixed.items()},
            "state_names": list(self.state_names),
            "points": [{"params": {k: float(v) for k, v in pt.params.items()},
                        "x": [float(v) for v in pt.x], **self._point_fields(pt),
                        "label": pt.label} for pt in self.points],
            "diagnostics": {"success": self.success, "message": self.message,
                            **self.diagnostics},
        }

    def _point_fields(self, pt: Any) -> dict:
        raise NotImplementedError

    @classmethod
    def _read(cls, d: dict, point: Any) -> "Curve":
        """The curve of document d, each point made by point(entry, params, x)."""
        check_schema(d, CURVE_SCHEMA)
        # documents written before fold curves existed have no "curve": Hopf curves
        if d.get("curve", "HB") != cls.kind:
            raise ValueError(f"a curve of {d.get('curve')} points, not of {cls.kind} points")
        diag = dict(d.get("diagnostics") or {})
        points = [point(q, {k: float(v) for k, v in q["params"].items()},
                        np.asarray(q["x"], dtype=float)) for q in d["points"]]
        return cls(list(d["parameters"]), dict(d.get("fixed", {})),
                   list(d.get("state_names", [])), points, bool(diag.pop("success", True)),
                   str(diag.pop("message", "")), diag)


@dataclass
class HopfCurve(Curve):
    """A curve of Hopf points."""

    kind = "HB"

    @property
    def omega(self) -> np.ndarray:
        return np.array([pt.omega for pt in self.points])

    def _point_fields(self, pt: HopfCurvePoint) -> dict:
        return {"omega": float(pt.omega), "first_lyapunov": opt_float(pt.first_lyapunov)}

    @classmethod
    def from_dict(cls, d: dict) -> "HopfCurve":
        return cls._read(d, lambda q, params, x: HopfCurvePoint(
            params, x, float(q["omega"]), q.get("first_lyapunov"), q.get("label")))


@dataclass
class FoldCurve(Curve):
    """A curve of fold (LP) points."""

    kind = "LP"

    @property
    def fold_coefficient(self) -> np.ndarray:
        """a at every point (NaN where undefined)."""
        return np.array([np.nan if pt.fold_coefficient is None else pt.fold_coefficient
                         for pt in self.points])

    def _point_fields(self, pt: FoldCurvePoint) -> dict:
        return {"omega": None, "first_lyapunov": None,
                "fold_coefficient": opt_float(pt.fold_coefficient)}

    @classmethod
    def from_dict(cls, d: dict) -> "FoldCurve":
        return cls._read(d, lambda q, params, x: FoldCurvePoint(
            params, x, q.get("fold_coefficient"), q.get("label")))
