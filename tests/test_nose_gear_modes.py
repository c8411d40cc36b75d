"""The paper's comparison made on ours: the first lateral bending, torsion and fore-aft
(longitudinal) bending frequencies of the settled gear (V = 10 m/s, Fz = 20 kN, nominal damper)
with 0 normal modes per flexible body (NoseGear.fmu, the study model) and with 10
(NoseGearModes10.fmu, built from the same source).

The frequencies are |lambda| / 2 pi of the eigenvalues of the Jacobian at the equilibrium; a
mode is named by its eigenvector's content, seen through the outputs that measure torsion (the
piston's bottom node relative to the cylinder's top about the strut axis) and lateral and
fore-aft bending (the strut axis at the piston's bottom node relative to the housing), each
turned into a displacement: bending angles times the housing-to-axle length, torsion and
steering times 0.2 m (about the radius of gyration about the strut axis of the wheel and axle,
sqrt(1.03 kg m2 / 35 kg)). The heave and steering modes below 10 Hz are left out.

Both FMUs are Rayleigh-Ritz models of one mesh with nested bases (10 normal modes add to the
constraint modes), so the 10-mode frequencies are not above the 0-mode ones (the tire and damper
couple the modes, so this holds for these lightly damped modes, checked to 1e-6). Their
difference stays below 1 %: the boundary holds every loaded dof, so the constraint modes alone
represent the static response exactly, and the lowest fixed-interface modes (above 800 Hz) sit a
decade above these. The numbers are the README's ("Flexible bodies").
"""
from __future__ import annotations

import numpy as np
import pytest
from test_nose_gear_fmu import Gear

from harness.fmi.embedded import embedded_fmu

OUTPUTS = ["out_steering_angle", "out_piston_yaw", "out_strut_bending", "out_strut_bending_fore_aft", "out_stroke"]
KINDS = {"torsion": 1, "lateral bending": 2, "fore-aft bending": 3}
README_HZ = {"torsion": 57.672, "lateral bending": 47.312, "fore-aft bending": 43.390}


def settled_modes(path) -> tuple[dict[str, float], list[float]]:
    g = Gear(path)
    try:
        g.inputs(V=10.0, Fz=20e3)
        x = g.equilibrium(g.x0, tol=1e-9)
        sizes = g.get("n_normal_modes", "size_modal_coordinates", "size_independent_states")

        def out(y):
            g.f(y)
            return np.array(g.get(*OUTPUTS))

        H = np.zeros((len(OUTPUTS), g.n))
        for j in range(g.n):
            e = np.zeros(g.n)
            e[j] = 1e-6 * max(g.nominal[j], abs(x[j]))
            H[:, j] = (out(x + e) - out(x - e)) / (2 * e[j])
        g.f(x)
        L = x[g.index["airframe_z"]] - g.get("wheel_radius")[0]  # housing to axle, to a few %
        weights = np.array([0.2, 0.2, L, L, 1.0])
        w, vecs = np.linalg.eig(g.jac(x))
        found: dict[str, float] = {}
        for k in np.argsort(np.abs(w)):
            hz = abs(w[k]) / (2 * np.pi)
            if w[k].imag <= 0 or hz < 10:
                continue
            content = weights * np.abs(H @ vecs[:, k])
            for kind, row in KINDS.items():
                if kind not in found and np.argmax(content) == row:
                    found[kind] = hz
        return found, sizes
    finally:
        g.close()


@pytest.fixture(scope="module")
def frequencies(gear_fmu):
    return {0: settled_modes(gear_fmu), 10: settled_modes(embedded_fmu("NoseGearModes10"))}


def test_both_fmus_have_the_three_modes(frequencies):
    for n, (found, sizes) in frequencies.items():
        print(f"{n:2d} normal modes per body: " + ", ".join(f"{k} {v:.4f} Hz" for k, v in found.items()))
        assert sorted(found) == sorted(KINDS)
    assert frequencies[0][1] == [0, 29, 66]
    assert frequencies[10][1] == [10, 29 + 4 * 10, 66 + 2 * 40]
    for kind, hz in README_HZ.items():
        assert frequencies[0][0][kind] == pytest.approx(hz, abs=0.01)


def test_normal_modes_lower_the_frequencies_by_less_than_one_percent(frequencies):
    for kind in KINDS:
        f0, f10 = frequencies[0][0][kind], frequencies[10][0][kind]
        print(f"{kind}: {f0:.4f} Hz -> {f10:.4f} Hz ({(f10 - f0) / f0:+.2e})")
        assert f10 <= f0 * (1 + 1e-6)
        assert (f0 - f10) / f0 < 0.01
