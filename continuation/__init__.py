"""fmubif.continuation: numerical continuation of equilibria of any x' = f(x, p).

Pseudo-arclength continuation with stability from the eigenvalues of f_x, detection and
location of Hopf (HB), fold (LP) and branch (BP) points, the frequency and first Lyapunov
coefficient at every Hopf point; continuation of Hopf points in two parameters with
generalised Hopf (GH), zero-Hopf (ZH) and double Hopf (HH) points; of fold points in two
parameters with cusp (CP), Bogdanov-Takens (BT) and zero-Hopf (ZH) points; branch
switching at branch points (BP); continuation of the periodic orbits born at a Hopf point,
with Floquet multipliers and LPC, PD and NS points (periodic.py). numpy and scipy only.

Example (the Brusselator; Hopf at B = 1 + A^2 with frequency A)::

    from dataclasses import replace

    import numpy as np
    from continuation import (CURVE_STEPS, ContinuationOptions, FoldCurveOptions,
                              FunctionSystem, HopfCurveOptions, Steps, continue_equilibrium,
                              continue_fold, continue_hopf, fold_start, format_special_table,
                              hopf_start, plot_branch, plot_fold_curve, switch_branch)

    def brusselator(x, p):
        A, B = p
        return np.array([A - (B + 1) * x[0] + x[0] ** 2 * x[1],
                         B * x[0] - x[0] ** 2 * x[1]])

    system = FunctionSystem(brusselator, n=2, parameter_names=["A", "B"],
                            state_names=["X", "Y"])
    options = ContinuationOptions(parameter="B", p_min=1.0, p_max=8.0, steps=Steps(ds=0.05))
    branch = continue_equilibrium(system, x0=[2.0, 0.5], p0=[2.0, 1.0], options=options)

    print(format_special_table(branch))           # HB at B = 5, omega = 2
    hopf = branch.special_of("HB")[0]
    print(hopf.p, hopf.omega, hopf.criticality)
    document = branch.to_dict()                    # the branch.json document
    ax = plot_branch(branch, y="Y")                # stable solid, unstable dashed
    ax.figure.savefig("brusselator.png")

    # the Hopf point continued in (B, A): the curve B = 1 + A^2
    curve = continue_hopf(system, *hopf_start(system, branch, hopf),
                          HopfCurveOptions(parameters=("B", "A"), p_min=(0, 0.5),
                                           p_max=(20, 3), steps=replace(CURVE_STEPS, ds=0.1)))
    print(curve.param("A"), curve.param("B"), curve.omega)
    document = curve.to_dict()                     # the fmubif.curve/1 document

    # folds of x' = b1 + b2 x - x^3 continued in (b1, b2): 4 b2^3 = 27 b1^2, a cusp at 0
    cusp = FunctionSystem(lambda x, p: np.array([p[0] + p[1] * x[0] - x[0] ** 3]), 1,
                          ["b1", "b2"])
    branch = continue_equilibrium(cusp, [-1.5], [-1.5, 1.0],
                                  ContinuationOptions(parameter="b1", p_min=-2, p_max=2))
    folds = continue_fold(cusp, *fold_start(cusp, branch, branch.special_of("LP")[0]),
                          FoldCurveOptions(parameters=("b1", "b2"), p_min=(-2, -1),
                                           p_max=(2, 2), direction=-1,
                                           steps=replace(CURVE_STEPS, ds=0.05)))
    print(folds.special_of("CP")[0].params)        # {'b1': ~0, 'b2': ~0}
    ax = plot_fold_curve(folds)

    # branch switching: from x = 0 of x' = p x - x^2 onto x = p at the BP p = 0
    tc = FunctionSystem(lambda x, p: np.array([p[0] * x[0] - x[0] ** 2]), 1, ["p"])
    options = ContinuationOptions(parameter="p", p_min=-1, p_max=1, steps=Steps(ds=0.1))
    trivial = continue_equilibrium(tc, [0.0], [-1.0], options)
    other = switch_branch(tc, trivial, trivial.special_of("BP")[0], options, direction=+1)
    print(other.p, other.x[:, 0])                  # x = p from the BP to p = 1
"""
from __future__ import annotations

import importlib
from typing import Any

# Each public name and the module that defines it, imported on first use: whoever needs a
# result type does not pay for the solvers' scipy imports.
_WHERE = {
    "continue_equilibrium": "arclength", "Branch": "branch", "BranchPoint": "branch",
    "SpecialPoint": "branch", "format_special_table": "branch", "switch_branch": "branch_switch",
    "FoldCurve": "curve", "FoldCurvePoint": "curve", "HopfCurve": "curve", "HopfCurvePoint": "curve",
    "CycleBranch": "cycle", "CyclePoint": "cycle", "CycleSpecialPoint": "cycle",
    "continue_fold": "fold_curve", "fold_start": "fold_curve", "continue_hopf": "hopf_curve",
    "hopf_start": "hopf_curve", "first_lyapunov": "normal_form", "ContinuationOptions": "options",
    "CURVE_STEPS": "options", "CYCLE_STEPS": "options", "CycleOptions": "options",
    "FoldCurveOptions": "options", "HopfCurveOptions": "options", "Steps": "options",
    "continue_cycles": "periodic", "continue_cycles_from_orbit": "periodic",
    "resume_cycles": "periodic", "plot_branch": "plot", "plot_cycle_amplitude": "plot",
    "plot_fold_curve": "plot", "plot_hopf_curve": "plot", "EvaluationError": "system",
    "FunctionSystem": "system", "System": "system",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'continuation' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
