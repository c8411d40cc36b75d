"""The calibrated NoseGear.fmu reproduces the paper's findings (Figs. 6 and 7).

Leaking shimmy damper (damper_scale = 0.03) at Fz = 20 kN: on the branch V = 1 -> 80 m/s two
supercritical Hopf points, within 10 % of the paper's 5.8 and 75 m/s, stable below the first,
unstable between, stable above the second. Nominal damper: no Hopf point, stable from 1 to
80 m/s at light, nominal and heavy load. The tire's load law gives Cfa and sigma. The calibration and the full table:
fmu_src/models/nose_gear/README.md ("Calibration").
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.analysis import BranchRequest, run_branch
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem
from harness.settle import SettleOptions, settle

PAPER_HOPF_SPEEDS = (5.8, 75.0)  # m/s, Fig. 6
TOLERANCE = 0.10                  # relative, the bound


def branch(fmu: Path, Fz: float, damper_scale: float):
    return run_branch(BranchRequest(fmu, "V", 1.0, 80.0, {"Fz": Fz, "damper_scale": damper_scale})).branch


def test_leaking_damper_two_supercritical_hopf_points_at_20_kN(gear_fmu):
    b = branch(gear_fmu, 20e3, 0.03)
    hopf = sorted(b.special_of("HB"), key=lambda h: h.p)
    print("HB at 20 kN: " + ", ".join(f"V = {h.p:.3f} m/s, omega = {h.omega:.2f} rad/s, "
                                      f"l1 = {h.first_lyapunov:.3e}" for h in hopf))
    assert len(hopf) == 2
    for h, paper in zip(hopf, PAPER_HOPF_SPEEDS):
        assert h.p == pytest.approx(paper, rel=TOLERANCE)
        assert h.criticality == "supercritical" and h.first_lyapunov < 0
    # the steering (shimmy) mode: 10-20 Hz, faster at the upper point
    assert 60 < hopf[0].omega < hopf[1].omega < 130
    for pt in b.points:
        if pt.label != "HB":  # at a Hopf point the pair is on the axis
            assert pt.stable == (not hopf[0].p < pt.p < hopf[1].p), f"V = {pt.p}"


@pytest.mark.parametrize("Fz", [5e3, 20e3, 40e3])
def test_nominal_damper_is_stable_over_the_envelope(gear_fmu, Fz):
    b = branch(gear_fmu, Fz, 1.0)
    assert not b.special_of("HB")
    assert all(pt.stable for pt in b.points)
    assert b.points[0].p == pytest.approx(1.0) and b.points[-1].p == pytest.approx(80.0)


def test_tire_follows_the_magic_formula_load_law(gear_fmu):
    """Cfa and sigma scale with sin(2 atan(Fz/tire_Fz_peak)) of the settled tire load; their ratio,
    the lateral tire stiffness, does not depend on the load (README: 2.578e5 N/rad, 0.3966 m at 20 kN)."""
    with FmuModel(gear_fmu) as model:
        system = FmuSystem(model, ["Fz"])
        start = {v.name: float(v.start) for v in model.model_description.modelVariables if v.start is not None}
        ratios = []
        for Fz in (5e3, 20e3, 40e3):
            # Newton from the start values (the rest equilibrium at 20 kN): a touchdown
            # simulation of the flexible gear would cost ~10 s per simulated second
            x = settle(system, np.array([Fz]), options=SettleOptions(t_max=0.0)).x
            Fz_tire, Cfa, sigma = system.outputs(x, np.array([Fz]), ["out_tire_Fz", "out_tire_Cfa", "out_tire_sigma"])
            law = math.sin(2 * math.atan(Fz_tire / start["tire_Fz_peak"]))
            assert Cfa == pytest.approx(start["Cfa"] * law, rel=1e-9)
            assert sigma == pytest.approx(start["sigma"] * law, rel=1e-9)
            ratios.append(Cfa / sigma)
            if Fz == 20e3:
                assert (Cfa, sigma) == (pytest.approx(2.578e5, abs=50), pytest.approx(0.3966, abs=5e-5))  # the README's digits
        assert ratios == pytest.approx([start["Cfa"] / start["sigma"]] * 3, rel=1e-9)
