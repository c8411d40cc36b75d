"""The fold of cycles (LPC) of the Bautin normal form, against its closed form.

    x' = beta1 x - y + beta2 x r^2 - x r^4,   y' = x + beta1 y + beta2 y r^2 - y r^4

In polar form r' = r (beta1 + beta2 r^2 - r^4), theta' = 1. With beta2 > 0 the Hopf point
beta1 = 0 is subcritical; its cycles rho = r^2 solve beta1 = rho^2 - beta2 rho, which is
least, -beta2^2 / 4, at rho = beta2 / 2: the family turns there (LPC). Every cycle has
period 2 pi; its nontrivial Floquet exponent is the radial linearisation
d/dr [r (beta1 + beta2 r^2 - r^4)] = 2 rho (beta2 - 2 rho), so the multiplier is
exp(4 pi rho (beta2 - 2 rho)): unstable on the inner cycles, 1 at the LPC, stable beyond.
"""
from dataclasses import replace

import numpy as np
import pytest

from continuation import CYCLE_STEPS, CycleOptions, continue_cycles
from continuation.system import FunctionSystem

# Closed-form values are reproduced to ~1e-14 (LPC parameter) and ~4e-11 (amplitude) with
# 20 intervals of degree 4; the issue asks for 1e-6 relative at the LPC.
LPC_TOL = 1e-6
# Multipliers, amplitudes and periods elsewhere: collocation and Newton error ~1e-9.
TOL = 1e-7


def bautin() -> FunctionSystem:
    def f(x, p):
        beta1, beta2 = p
        r2 = x[0] ** 2 + x[1] ** 2
        g = beta1 + beta2 * r2 - r2 ** 2
        return np.array([g * x[0] - x[1], x[0] + g * x[1]])
    return FunctionSystem(f, 2, ["beta1", "beta2"], ["x", "y"])


@pytest.fixture(scope="module", params=[1.0, 0.6])
def case(request):
    beta2 = request.param
    opts = CycleOptions(parameter="beta1", p_min=-1.0, p_max=0.2,
                        steps=replace(CYCLE_STEPS, ds=0.02, ds_max=0.1, max_points=80),
                        ntst=20, ncol=4)
    branch = continue_cycles(bautin(), np.zeros(2), np.array([0.0, beta2]), 1.0, opts)
    assert branch.success, branch.message
    return beta2, branch


def test_lpc_is_detected_once_and_located(case):
    beta2, branch = case
    (lpc,) = branch.special_of("LPC")
    assert lpc.p == pytest.approx(-beta2 ** 2 / 4, rel=LPC_TOL)
    assert lpc.amplitude == pytest.approx(np.full(2, np.sqrt(beta2 / 2)), rel=LPC_TOL)
    assert lpc.period == pytest.approx(2 * np.pi, rel=TOL)
    # the second multiplier 1 (besides the trivial one) at the fold
    assert abs(lpc.multiplier - 1.0) < 1e-6
    assert branch.points[lpc.index].label == "LPC"
    assert not branch.special_of("PD") and not branch.special_of("NS")


def test_family_turns_at_the_lpc(case):
    beta2, branch = case
    (lpc,) = branch.special_of("LPC")
    p = branch.p
    # subcritical: the family leaves the Hopf point towards beta1 < 0 and comes back
    assert np.all(np.diff(p[: lpc.index + 1]) < 0)
    assert np.all(np.diff(p[lpc.index:]) > 0)
    assert branch.points[-1].label == "UZ" and branch.points[-1].p == 0.2


def test_multipliers_and_stability_on_both_sides(case):
    beta2, branch = case
    (lpc,) = branch.special_of("LPC")
    for k, pt in enumerate(branch.points[1:], start=1):
        rho = pt.amplitude[0] ** 2
        assert rho == pytest.approx(rho_of(pt.p, beta2, inner=k < lpc.index), abs=TOL)
        other = max(pt.multipliers, key=lambda m: abs(m - 1.0))
        assert abs(other - np.exp(4 * np.pi * rho * (beta2 - 2 * rho))) < TOL * max(1, abs(other))
        if k < lpc.index:
            assert not pt.stable
        elif k > lpc.index:
            assert pt.stable


def rho_of(beta1: float, beta2: float, inner: bool) -> float:
    """The root of rho^2 - beta2 rho - beta1 = 0 on the inner or outer part of the family."""
    disc = np.sqrt(max(beta2 ** 2 + 4 * beta1, 0.0))
    return 0.5 * (beta2 - disc) if inner else 0.5 * (beta2 + disc)


def test_chord_corrector_finds_the_same_lpc_with_fewer_jacobians():
    beta2 = 1.0
    results = {}
    for chord, target in ((False, 4), (True, 8)):
        opts = CycleOptions(parameter="beta1", p_min=-1.0, p_max=0.2,
                            steps=replace(CYCLE_STEPS, ds=0.02, ds_max=0.1, max_points=80,
                                          newton_target_iter=target),
                            ntst=20, ncol=4, chord=chord)
        branch = continue_cycles(bautin(), np.zeros(2), np.array([0.0, beta2]), 1.0, opts)
        assert branch.success, branch.message
        (lpc,) = branch.special_of("LPC")
        assert lpc.p == pytest.approx(-beta2 ** 2 / 4, rel=LPC_TOL)
        d = branch.diagnostics
        results[chord] = d["njev"] / len(branch.points)
    assert results[True] < 0.8 * results[False]
