"""NoseGear.fmu refuses non-physical parameters and inputs with fmi2Error and a logged message
naming the variable, keeps the old value and stays usable; it never crashes.

Single ranges live in the variable table (min/max, checked by the FMI wrapper); conditions that
tie several variables together in NoseGear::check_values. V = 0 is admissible: the tire's lag is
written in the relaxation-length form sigma dFy/dt = -Cfa Vy - |Vx|_s Fy (|Vx|_s > 0 smoothed),
regular at standstill. See fmu_src/models/nose_gear/README.md ("Admissible values").
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from harness.errors import FmiCallError
from harness.fmi.fmu import FmuModel


@pytest.fixture
def gear(gear_fmu):
    with FmuModel(gear_fmu) as model:
        yield model


def derivatives(model: FmuModel, x: np.ndarray) -> np.ndarray:
    model.set_states(x)
    return model.get_derivatives()


BAD = [
    ("V", -1.0, "outside its range"),                  # the study rolls forwards
    ("V", math.nan, "outside its range"),
    ("Fz", 0.0, "tops out"),                           # below the gas preload: no extension stop
    ("Fz", -5e3, "outside its range"),
    ("shock_damping", -5e3, "outside its range"),      # negative damping
    ("damper_c1", math.inf, "outside its range"),
    ("modal_damping", 1.5, "outside its range"),       # fixed: a damping ratio in [0, 1]
    ("steel_modulus", 0.0, "outside its range"),
    ("tire_kz", 0.0, "outside its range"),             # the tire must carry the load
    ("Cfa", math.nan, "outside its range"),
    ("sigma", 0.0, "outside its range"),
    ("rp", -0.04, "outside its range"),
    ("damper_scale", -0.03, "outside its range"),
    ("tire_Fz_peak", -1.0, "outside its range"),
    ("gas_p0", 1e7, "tops out"),                       # preload above the load
    ("trail", -0.1, "outside its range"),              # fixed: refused at re-initialisation
    ("rake", 1.0, "outside its range"),
    ("cylinder_wall", 0.08, "less than half of cylinder_diameter"),
    ("piston_diameter", 0.13, "does not fit in the cylinder bore"),
    ("wheel_mass", -25.0, "outside its range"),
]


@pytest.mark.parametrize("name, value, why", BAD, ids=[f"{n}={v}" for n, v, _ in BAD])
def test_bad_value_is_an_error_naming_the_variable(gear, name, value, why):
    x = gear.get_states()
    before = derivatives(gear, x)
    old = gear.values.get(name)
    with pytest.raises(FmiCallError) as err:
        gear.set({name: value})
    logged = " | ".join(err.value.log)
    assert err.value.status == 3  # fmi2Error, not fmi2Fatal
    assert name in logged and why in logged, logged
    # the old value stays and the instance still answers as before
    assert gear.values.get(name) == old
    assert np.array_equal(derivatives(gear, x), before)
    gear.set({"V": 20.0})  # and accepts good values
    assert np.all(np.isfinite(derivatives(gear, x)))


def test_standstill_is_admissible(gear):
    gear.set({"V": 0.0})
    dx = derivatives(gear, gear.get_states())
    assert np.all(np.isfinite(dx)) and np.max(np.abs(dx)) < 1e-6  # the static equilibrium holds


def test_lightest_admissible_load(gear):
    """The load just above the gas preload is accepted (the strut barely compressed)."""
    preload = float(gear.variables["gas_p0"].start) * float(gear.variables["gas_area"].start)
    gear.set({"Fz": preload})  # the gear's own weight adds to it
    assert np.all(np.isfinite(derivatives(gear, gear.get_states())))
