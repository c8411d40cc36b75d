"""Options of every continuation, as small frozen dataclasses: `Steps` (step sizes, the
corrector and the point budget, which all of them share), and the options of equilibria,
of Hopf and fold curves and of periodic orbits, each holding its `steps`.

Each kind keeps its own default steps: Steps() for equilibria, CURVE_STEPS for curves,
CYCLE_STEPS for periodic orbits. To change a few of them and keep the others, replace
them in the kind's defaults: CycleOptions(steps=replace(CYCLE_STEPS, ds=0.01)); a bare
Steps(ds=0.01) there would bring the equilibria's tolerances along.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional


def _positive(values: tuple[float, ...]) -> bool:
    return all(math.isfinite(v) and v > 0 for v in values)


def _check_direction(direction: int) -> None:
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction}")


@dataclass(frozen=True)
class Steps:
    """How a continuation steps: step sizes, the corrector, the point budget.

    ds, ds_min, ds_max   initial, smallest and largest pseudo-arclength step, in the norm
                   of the continuation's unknowns (see the options that hold these steps).
    ds_growth, ds_shrink   bounds of the step factor from one step to the next; a failed
                   step is retried with ds * ds_shrink.
    max_angle      largest accepted angle (radians) between consecutive tangents.
    max_points     budget of regular points (the start included); the last one is UZ.
    newton_tol     corrector convergence: the Newton step below newton_tol * (1 + |u|) ...
    residual_tol   ... and the residual below residual_tol.
    max_newton_iter   corrector iterations before the step counts as failed.
    newton_target_iter   the step grows when the corrector converges within this many
                   iterations and shrinks when it needs more; a chord corrector (equilibria,
                   curves: each iteration costs one f) also shrinks it when it has to
                   re-evaluate the Jacobian (2n f by finite differences).
    """

    ds: float = 1e-2
    ds_min: float = 1e-8
    ds_max: float = 0.5
    ds_growth: float = 2.0
    ds_shrink: float = 0.5
    max_angle: float = 0.2
    max_points: int = 500
    newton_tol: float = 1e-10
    residual_tol: float = 1e-9
    max_newton_iter: int = 12
    newton_target_iter: int = 5

    def __post_init__(self) -> None:
        if not 0 < self.ds_min <= self.ds <= self.ds_max:
            raise ValueError("need 0 < ds_min <= ds <= ds_max")
        if not 0 < self.ds_shrink < 1 < self.ds_growth:
            raise ValueError("need 0 < ds_shrink < 1 < ds_growth")
        if self.max_points < 1 or self.max_newton_iter < 1:
            raise ValueError("max_points and max_newton_iter must be positive")


# A curve needs fewer points than a branch; a periodic orbit has ~ntst*ncol*n unknowns, so
# its steps start longer, its corrector has a looser residual and fewer iterations.
CURVE_STEPS = Steps(max_points=200)
CYCLE_STEPS = Steps(ds=0.05, ds_min=1e-6, ds_growth=1.5, max_angle=0.3, max_points=200,
                    residual_tol=1e-8, max_newton_iter=10, newton_target_iter=4)


@dataclass(frozen=True)
class ContinuationOptions:
    """How to continue an equilibrium branch in one parameter.

    parameter      name or index of the parameter that varies; the others stay fixed.
    p_min, p_max   the branch stops at these bounds with a point exactly on them (UZ).
    direction      +1 to start towards increasing parameter, -1 towards decreasing.
    steps          steps in the Euclidean norm of (x, p); the corrector's step test is
                   componentwise (each |du_i| below newton_tol * (1 + |u_i|)), its
                   residual |f|_inf.
    detect_hopf, detect_fold, detect_bp   which special points to detect and locate.
    dense_max_n    systems with n above this get only `n_eigs` eigenvalues per shift
                   near the imaginary axis (scipy.sparse.linalg.eigs, shift-invert).
    n_eigs         eigenvalues per ARPACK shift i*w along the imaginary axis (large systems).
    normal_form_step   finite-difference step, relative to max(1, |x|_inf), of the second
                   and third derivatives in the first Lyapunov coefficient.
    """

    parameter: str | int = 0
    p_min: float = -float("inf")
    p_max: float = float("inf")
    direction: int = 1
    steps: Steps = Steps()
    detect_hopf: bool = True
    detect_fold: bool = True
    detect_bp: bool = True
    dense_max_n: int = 100
    n_eigs: int = 16
    normal_form_step: float = 1e-2

    def __post_init__(self) -> None:
        if not self.p_min < self.p_max:
            raise ValueError(f"need p_min < p_max, got {self.p_min}, {self.p_max}")
        _check_direction(self.direction)


@dataclass(frozen=True)
class CurveOptions:
    """How to continue a curve of codimension-1 points (Hopf or fold) in two parameters.

    parameters     the two free parameters (names or indices): the one the point was
                   found in, then the new one. All others stay fixed.
    p_min, p_max   bounds of the two parameters; the curve ends exactly on one (UZ).
    direction      +1 to start towards increasing second parameter, -1 decreasing.
    steps          steps (default CURVE_STEPS) in the Euclidean norm of the defining
                   system's unknowns, weighted by `scales`, tested as on equilibria.
    normal_form_step   finite-difference step, relative to max(1, |x|_inf), of the second
                   (and third) derivatives in the normal-form coefficients.
    scales         the step's norm (and the angle between tangents) measures the two
                   parameters in units of these, e.g. the sides of the box: parameters of
                   different units (m/s and N) then step alike, and a turn in either is
                   resolved. None: in their own units.
    """

    parameters: tuple[str | int, str | int] = (0, 1)
    p_min: tuple[float, float] = (-float("inf"), -float("inf"))
    p_max: tuple[float, float] = (float("inf"), float("inf"))
    direction: int = 1
    steps: Steps = CURVE_STEPS
    normal_form_step: float = 1e-2
    scales: Optional[tuple[float, float]] = None

    def __post_init__(self) -> None:
        if len(self.parameters) != 2 or self.parameters[0] == self.parameters[1]:
            raise ValueError(f"need two different parameters, got {self.parameters}")
        if not all(lo < hi for lo, hi in zip(self.p_min, self.p_max)):
            raise ValueError(f"need p_min < p_max, got {self.p_min}, {self.p_max}")
        _check_direction(self.direction)
        if self.scales is not None and not (len(self.scales) == 2 and _positive(self.scales)):
            raise ValueError(f"scales must be two positive finite numbers, got {self.scales}")


@dataclass(frozen=True)
class HopfCurveOptions(CurveOptions):
    """How to continue a Hopf point in two parameters (fields of CurveOptions, and)

    omega_scale    the step's norm measures the frequency in units of this (e.g. that of
                   the start point): along a gear's curve omega moves by tens of rad/s
                   while the parameters move by a fraction of their ranges, and in rad/s
                   it would take up all of the step. None: in rad/s.
    detect_gh, detect_zh, detect_hh   locate generalised Hopf (l1 = 0), zero-Hopf (a real
                   eigenvalue at 0) and double Hopf (a second pair on the axis) points.
    detect_tp      locate the turning points of the curve in its second parameter (TP: the
                   extremes of a2 along the curve, e.g. the nose of a stability boundary).
    """

    omega_scale: Optional[float] = None
    detect_gh: bool = True
    detect_zh: bool = True
    detect_hh: bool = True
    detect_tp: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.omega_scale is not None and not _positive((self.omega_scale,)):
            raise ValueError(f"omega_scale must be positive and finite, got {self.omega_scale}")


@dataclass(frozen=True)
class FoldCurveOptions(CurveOptions):
    """How to continue a fold (LP) point in two parameters (fields of CurveOptions, and)

    detect_cp, detect_bt, detect_zh   locate cusp (the quadratic coefficient <w, f_xx(v, v)>
                   vanishes), Bogdanov-Takens (a second eigenvalue at 0) and zero-Hopf (a
                   pair +-i omega on the axis beside the zero eigenvalue) points.
    """

    detect_cp: bool = True
    detect_bt: bool = True
    detect_zh: bool = True


@dataclass(frozen=True)
class CycleOptions:
    """How to continue a family of periodic orbits in one parameter.

    parameter      name or index of the parameter that varies; the others stay fixed.
    p_min, p_max   the family stops at these bounds, with a point exactly on them (UZ).
    steps          steps (default CYCLE_STEPS) in the norm
                   sqrt(int_0^1 |x / scales|^2 ds + T^2 + p^2) (time s scaled to [0, 1]);
                   the corrector's step test is on |u|_inf, its residual that of the
                   collocation, periodicity and phase, both with states in units of the
                   scales. The step grows when the corrector needs at most
                   newton_target_iter iterations, chord or not.
    scales         per-state scales (e.g. an FMU's nominal values): norms, the phase
                   condition and the corrector's tests measure state i in units of
                   scales[i]; None: 1 for every state.
    ntst, ncol     mesh intervals and collocation points per interval.
    adapt_every    redistribute the mesh (equidistributing the collocation error estimate)
                   every this many points, and twice on a start orbit; 0: fixed uniform mesh.
    amplitude0     from a Hopf point: the first orbit has x* + amplitude0 Re(q e^(2 pi i s))
                   as its first harmonic (|q / scales|_2 = 1), in units of the scales.
    direction      from an orbit: +1 to start towards increasing parameter, -1 decreasing.
    chord          keep the corrector's Jacobian while the residual contracts fast (chord
                   iterations cost f only, a Jacobian f_x at every collocation point: worth
                   it for large systems with finite-difference Jacobians, e.g. an FMU;
                   chords need about twice the iterations, so raise newton_target_iter).
                   Without it, only the first iteration of a step reuses the Jacobian of
                   the previous point, which the tangent needs anyway.
    resolution_tol   a mode is resolved by the mesh when the multiplier the mesh makes of
                   it is within this of exp(lam T) (as for the trivial multiplier, 1e-3 is
                   where a multiplier stops being worth reading).
    detect_lpc, detect_pd, detect_ns   which special points to detect and locate.
    end_at_hopf    end the family where its amplitude returns to zero, at the Hopf point
                   there (label HB), instead of continuing through the equilibrium.
    locate_tol     Brent tolerance on the arclength, relative to the step; near an LPC the
                   parameter is quadratic in the arclength, so the parameter error is
                   ~ curvature * (locate_tol * ds)^2, far below the Newton tolerance.
    store_profiles keep the node values of every orbit in the result (for plotting).
    """

    parameter: str | int = 0
    p_min: float = -float("inf")
    p_max: float = float("inf")
    steps: Steps = CYCLE_STEPS
    ntst: int = 40
    ncol: int = 4
    adapt_every: int = 3
    amplitude0: float = 1e-2
    scales: Optional[tuple[float, ...]] = None
    direction: int = 1
    chord: bool = False
    resolution_tol: float = 1e-3
    detect_lpc: bool = True
    detect_pd: bool = True
    detect_ns: bool = True
    end_at_hopf: bool = True
    locate_tol: float = 1e-8
    store_profiles: bool = True

    def __post_init__(self) -> None:
        if not self.p_min < self.p_max:
            raise ValueError(f"need p_min < p_max, got {self.p_min}, {self.p_max}")
        _check_direction(self.direction)
        if self.amplitude0 <= 0:
            raise ValueError(f"amplitude0 must be positive, got {self.amplitude0}")
        if self.adapt_every < 0:
            raise ValueError(f"adapt_every must be >= 0, got {self.adapt_every}")
        if not self.resolution_tol > 0:
            raise ValueError(f"resolution_tol must be positive, got {self.resolution_tol}")
        if self.scales is not None and not all(math.isfinite(v) and v > 0 for v in self.scales):
            raise ValueError(f"scales must be positive and finite, got {self.scales}")
