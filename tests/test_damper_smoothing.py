"""The gear's shimmy damper c2 w (sqrt(w^2 + w0^2) - w0) smooths |w| over the rate w0: its first
Lyapunov coefficient scales with 1/w0, its limit cycles (yaw rates of rad/s) hardly depend on
w0 (docs/damper_smoothing.md). Shown on CastorDamper (TrailingWheel's castor with this damper,
tests/fixtures/castor_damper) against closed forms and TrailingWheel itself, and on the gear.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from continuation import (CYCLE_STEPS, ContinuationOptions, CycleOptions, Steps, continue_cycles,
                          continue_equilibrium)
from harness.analysis import BranchRequest, run_branch
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem

CASTOR = dict(k=2000.0, c=7.0, e=0.1, Cfa=2.0e4, sigma=0.3, Iz=1.0)  # the FMUs' defaults
C2 = 1.0  # N m s^2/rad^2: yaw-rate amplitudes of ~5 rad/s at 15 m/s (psi ~ 0.1 rad)
W0S = (0.01, 0.02, 0.04)
V_FAR = 15.0  # where the cycles' yaw rate is ~550 w0


def castor_rhs(x: np.ndarray, V: float, w0: float) -> np.ndarray:
    """CastorDamper's equations, written independently of the C++."""
    q = CASTOR
    psi, w, fy = x
    damper = C2 * w * (np.sqrt(w * w + w0 * w0) - w0)
    return np.array([
        w,
        (-q["k"] * psi - q["c"] * w - damper - q["e"] * fy) / q["Iz"],
        (q["Cfa"] * (V * np.sin(psi) + q["e"] * w) - V * np.cos(psi) * fy) / q["sigma"],
    ])


def castor_jacobian(x: np.ndarray, V: float, w0: float) -> np.ndarray:
    q = CASTOR
    psi, w, fy = x
    r = np.sqrt(w * w + w0 * w0)
    d_damper = C2 * (r - w0 + w * w / r)
    return np.array([[0.0, 1.0, 0.0],
                     [-q["k"] / q["Iz"], (-q["c"] - d_damper) / q["Iz"], -q["e"] / q["Iz"]],
                     [(q["Cfa"] * V * np.cos(psi) + V * np.sin(psi) * fy) / q["sigma"],
                      q["Cfa"] * q["e"] / q["sigma"], -V * np.cos(psi) / q["sigma"]]])


def hopf_speeds() -> np.ndarray:
    """Routh-Hurwitz (docs/trailing_wheel.md): the roots in V of
    c Iz V^2 + (c^2 sigma - Iz Cfa e (sigma - e)) V + c sigma (Cfa e^2 + k sigma)."""
    c, iz, s, e, cfa, k = (CASTOR[n] for n in ("c", "Iz", "sigma", "e", "Cfa", "k"))
    return np.sort(np.roots([c * iz, c * c * s - iz * cfa * e * (s - e),
                             c * s * (cfa * e * e + k * s)]).real)


def closed_form_l1(V: float, c3: float) -> float:
    """l1 of the castor with cubic damper c3 at its Hopf speed V (docs/damper_smoothing.md):
    f is odd, so B = 0 and l1 = Re <p, C(q, q, conj q)> / (2 omega), with the eigenvectors in
    closed form and normalised as continuation.normal_form does (|q| = 1, <p, q> = 1)."""
    k, c, e, cfa, s, iz = (CASTOR[n] for n in ("k", "c", "e", "Cfa", "sigma", "Iz"))
    omega = np.sqrt((c * V + cfa * e**2 + k * s) / (iz * s))
    q = np.array([1.0, 1j * omega, (iz * omega**2 - k - 1j * c * omega) / e])  # A q = i w q
    q /= np.linalg.norm(q)
    u2 = -iz * (1j * omega + V / s) / e  # u = conj(p): u A = i w u, u3 = 1
    u = np.array([u2 * (1j * omega + c / iz) - cfa * e / s, u2, 1.0])
    u /= u @ q
    # third derivatives: of -c3 w^3 / Iz, and of V (-Cfa psi^3 / 6 + psi^2 Fy / 2) / sigma
    C = np.array([0.0, -6.0 * c3 / iz * abs(q[1]) ** 2 * q[1],
                  V / s * (-cfa * abs(q[0]) ** 2 * q[0] + q[0] ** 2 * np.conj(q[2])
                           + 2.0 * abs(q[0]) ** 2 * q[2])])
    return float((u @ C).real / (2.0 * omega))


def equilibrium_branch(fmu: Path, values: dict[str, float]):
    with FmuModel(fmu, start_values={**values, "V": 1.0}) as model:
        options = ContinuationOptions(parameter="V", p_min=1.0, p_max=80.0,
                                      steps=Steps(ds=1.0, ds_max=4.0))
        branch = continue_equilibrium(FmuSystem(model, ["V"]), np.zeros(3), [1.0], options)
    assert branch.success, branch.message
    return branch


@pytest.fixture(scope="module")
def castor_hopf(castor_damper_fmu: Path) -> dict[float, list]:
    """w0 -> the two HB of CastorDamper's branch V = 1 -> 80."""
    return {w0: equilibrium_branch(castor_damper_fmu, {"c2": C2, "w0": w0}).special_of("HB")
            for w0 in W0S}


def test_the_fixture_has_the_damper_law(castor_damper_fmu: Path) -> None:
    """f and the directional-derivative Jacobian against the equations written out here, at
    yaw rates below, at and far above w0 (both are the same double arithmetic: 1e-12)."""
    rng = np.random.default_rng(7)
    with FmuModel(castor_damper_fmu, start_values={"c2": C2, "w0": 0.02}) as model:
        system = FmuSystem(model, ["V"])
        for w in (0.0, 0.003, 0.02, -0.5, 6.0):
            x = np.array([rng.uniform(-0.2, 0.2), w, rng.uniform(-2e3, 2e3)])
            np.testing.assert_allclose(system.f(x, [12.0]), castor_rhs(x, 12.0, 0.02),
                                       rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(system.jac_x(x, [12.0]), castor_jacobian(x, 12.0, 0.02),
                                       rtol=1e-12, atol=1e-12)


def test_hopf_points_do_not_depend_on_w0(castor_hopf) -> None:
    """The damper has no linear part (its slope at w = 0 is 0), so both HB sit at the
    closed-form speeds of the undamped-by-c2 castor for every w0 (1e-8: the location's
    accuracy, as in test_analysis.py)."""
    for hopf in castor_hopf.values():
        np.testing.assert_allclose([h.p for h in hopf], hopf_speeds(), rtol=1e-8)


def test_l1_is_the_cubic_dampers_with_c3_c2_over_2w0(castor_hopf) -> None:
    """At both HB and w0 = 0.01, 0.02, 0.04, l1 equals the closed form with c3 = c2 / (2 w0)
    to 1e-5 relative. The finite-difference third derivatives (continuation.normal_form) see
    the damper's w^5 term, whose Taylor series converges only for |w| < w0: the stencil
    reaches w ~ 4e-4 rad/s (0.04 w0 at w0 = 0.01), Richardson leaves O((w / w0)^4).
    Measured: at most 6e-7 (w0 = 0.01, V1). The reported error estimate covers it too."""
    for w0, hopf in castor_hopf.items():
        for h in hopf:
            want = closed_form_l1(h.p, C2 / (2 * w0))
            assert h.first_lyapunov == pytest.approx(want, rel=1e-5)
            assert abs(h.first_lyapunov - want) <= h.first_lyapunov_error
            assert h.criticality == "supercritical"


def test_doubling_w0_halves_the_dampers_l1(castor_hopf) -> None:
    """l1 = l1_tire + c2 / (2 w0) L: the tire's sin psi and cos psi Fy add l1_tire (the
    closed form at c3 = 0: 1.5e-10 at V1, 2.6e-10 at V2, 3e-6 and 2e-5 of l1 at w0 = 0.01),
    the same for every w0. Less that, each doubling of w0 halves l1, to 1e-5 (l1's own
    accuracy, above; measured at most 5e-7)."""
    for i in range(2):
        damper = [castor_hopf[w0][i].first_lyapunov - closed_form_l1(castor_hopf[w0][i].p, 0.0)
                  for w0 in W0S]
        assert damper[0] / damper[1] == pytest.approx(2.0, rel=1e-5)
        assert damper[1] / damper[2] == pytest.approx(2.0, rel=1e-5)


def test_l1_equals_trailing_wheels_with_c3_c2_over_2w0(castor_hopf,
                                                       trailing_wheel_fmu: Path) -> None:
    """Second method: TrailingWheel.fmu (its own C++ cubic damper) through the same
    continuation; both are finite differences of the same accuracy, 1e-5 relative (measured
    6e-7 at w0 = 0.01)."""
    for w0, hopf in castor_hopf.items():
        theirs = equilibrium_branch(trailing_wheel_fmu, {"c3": C2 / (2 * w0)}).special_of("HB")
        np.testing.assert_allclose([h.first_lyapunov for h in hopf],
                                   [h.first_lyapunov for h in theirs], rtol=1e-5)


@pytest.fixture(scope="module")
def families(castor_damper_fmu: Path, castor_hopf) -> dict[float, object]:
    """w0 -> the cycle family from V1 to V_FAR (its last point, UZ, exactly at V_FAR). 20
    mesh intervals: the amplitude at V_FAR moves by 5e-6 relative from 10 to 20 and from 20
    to 40 intervals, far below the differences asserted. amplitude0 = 1e-4: the first orbit
    has a yaw rate of 1e-4 rad/s, well inside the cubic regime (w << w0)."""
    out = {}
    for w0 in W0S[:2]:
        hb = castor_hopf[w0][0]
        with FmuModel(castor_damper_fmu, start_values={"c2": C2, "w0": w0, "V": hb.p}) as model:
            system = FmuSystem(model, ["V"])
            options = CycleOptions(parameter="V", p_min=1.0, p_max=V_FAR, ntst=20, ncol=4,
                                   amplitude0=1e-4, scales=tuple(system.nominals),
                                   steps=replace(CYCLE_STEPS, ds_max=1.0, max_points=80))
            cycles = continue_cycles(system, hb.x, np.array([hb.p]), hb.omega, options)
        assert cycles.success, cycles.message
        assert cycles.points[-1].label == "UZ" and cycles.points[-1].p == V_FAR
        assert all(pt.stable for pt in cycles.points)  # supercritical, and stays so
        out[w0] = cycles
    return out


def test_cycle_amplitudes_far_from_onset_hardly_depend_on_w0(families) -> None:
    """Where the yaw rate W >> w0 the damper is c2 w |w| - c2 w0 w + O(w0^2 / W): first-
    harmonic balance gives c + c2 (8 W / (3 pi) - w0) = c_crit(V), so W moves by
    (3 pi / 8) dw0 = 0.0118 rad/s, relative (3 pi / 8) dw0 / W = 0.22 % at 15 m/s, the same
    for every state (the orbit scales as a whole). Asserted: every state's amplitude within
    1.5 times that, and dW itself within 3 % of (3 pi / 8) dw0, the first-harmonic balance's
    own error (its W is 0.5 % off the collocation's here, its dW 1 %). Measured: 0.217 % for
    all three states; dW = 0.01186, +0.7 %."""
    a, b = (families[w0].points[-1].amplitude for w0 in W0S[:2])
    dw0 = W0S[1] - W0S[0]
    predicted = 3 * np.pi / 8 * dw0
    w_yaw = a[1]
    assert w_yaw > 500 * W0S[0]  # far from the cubic regime
    assert np.all(np.abs(b / a - 1) < 1.5 * predicted / w_yaw)
    assert b[1] - a[1] == pytest.approx(predicted, rel=0.03)


def amplitude_at(cycles, V: float, state: int) -> float:
    """The amplitude at speed V, from a quadratic in V through the three orbits nearest V of
    the squared amplitude (W^2 is analytic in V near onset, W itself a square root)."""
    orbits = sorted((pt for pt in cycles.points if pt.label is None),
                    key=lambda pt: abs(pt.p - V))[:3]
    p = np.array([pt.p for pt in orbits])
    w2 = np.array([pt.amplitude[state] ** 2 for pt in orbits])
    assert p.min() < V < p.max()  # interpolated, not extrapolated
    return float(np.sqrt(np.polyval(np.polyfit(p - V, w2, 2), 0.0)))


def critical_damping_slope(V: float) -> float:
    """dc/dV along the castor's stability boundary F(c, V) = 0 (hopf_speeds) at (V, c)."""
    c, iz, s, e, cfa, k = (CASTOR[n] for n in ("c", "Iz", "sigma", "e", "Cfa", "k"))
    F_V = 2 * c * iz * V + c * c * s - iz * cfa * e * (s - e)
    F_c = iz * V * V + 2 * c * s * V + s * (cfa * e * e + k * s)
    return -F_V / F_c


def test_near_onset_the_amplitude_scales_with_sqrt_w0(families) -> None:
    """1e-4 m/s above V1 the yaw rate W is 1.7e-3 rad/s (0.17 w0 at w0 = 0.01): the cubic
    regime. First-harmonic balance of c2 w^3 / (2 w0) - c2 w^5 / (8 w0^3) (exact to leading
    order at a Hopf point) gives W = sqrt(8 w0 c_crit' (V - V1) / (3 c2)) (1 + (5/48) (W /
    w0)^2), c_crit' = dc/dV on the boundary: W grows as sqrt(w0), doubling w0 multiplies it
    by sqrt(2) (1 - (5/96) (W / w0)^2) = sqrt(2) (1 - 0.16 %). Both to 1e-3: the neglected
    terms, O((W / w0)^4) and the tire's l1 (3e-6 of it), and the interpolation are below
    1e-4. Measured: W 3e-5 and 1e-6 off, the ratio 3e-5. The contrast: 0.22 % at 15 m/s."""
    v1 = hopf_speeds()[0]
    mu = 1e-4
    w = [amplitude_at(families[w0], v1 + mu, 1) for w0 in W0S[:2]]
    assert w[0] < 0.2 * W0S[0]
    for wi, w0 in zip(w, W0S[:2]):
        leading = np.sqrt(8 * w0 * critical_damping_slope(v1) * mu / (3 * C2))
        assert wi == pytest.approx(leading * (1 + 5 / 48 * (wi / w0) ** 2), rel=1e-3)
    correction = 1 - 5 / 96 * (w[0] / W0S[0]) ** 2
    assert w[1] / w[0] == pytest.approx(np.sqrt(2) * correction, rel=1e-3)
    assert abs(w[1] / w[0] / np.sqrt(2) - 1) > 1e-3  # the correction is resolved


def test_gear_l1_scales_with_1_over_w0() -> None:
    """NoseGear at 20 kN with the leaking damper, its first HB (6.02 m/s), damper_w0 = 0.01
    and 0.02. The gear has other nonlinearities (tire, friction ellipse, kinematics): l1 =
    G + D / w0, so l1(0.01) / l1(0.02) = 2 - G / l1(0.02). Measured -5.133e-6 and -2.566e-6,
    ratio 2.0007: G = 2 l1(0.02) - l1(0.01) = +1.8e-9, within the error estimates (4e-9
    each), i.e. the damper's smoothing makes all of the gear's l1 there. Asserted: the ratio
    within 1 % of 2 (|G| < 1 % of l1(0.02)), four times what the error estimates allow
    (0.23 %, itself checked to stay below 0.5 %)."""
    from harness.fmi.embedded import embedded_fmu

    hopf = []
    for w0 in W0S[:2]:
        run = run_branch(BranchRequest(embedded_fmu("NoseGear"), "V", 1.0, 10.0,
                                       {"Fz": 20000.0, "damper_scale": 0.03, "damper_w0": w0}))
        assert run.branch.success, run.branch.message
        (hb,) = run.branch.special_of("HB")
        hopf.append(hb)
    assert hopf[0].p == pytest.approx(hopf[1].p, rel=1e-8)  # w0 has no linear effect
    allowance = sum(h.first_lyapunov_error / abs(h.first_lyapunov) for h in hopf)
    assert allowance < 0.005
    ratio = hopf[0].first_lyapunov / hopf[1].first_lyapunov
    assert ratio == pytest.approx(2.0, rel=0.01)
