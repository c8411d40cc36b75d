"""The Co-Simulation interface of the embedded FMUs (fmi2DoStep integrating with CVODE inside
the FMU), through fmpy as a co-simulation master, against fmpy's own integration of the Model
Exchange interface of the same binary."""

from __future__ import annotations

from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from harness.fmi.embedded import embedded_fmus

STATES = ["psi", "psi_dot", "Fy"]


def run(fmu: Path, fmi_type: str, speed: float, stop_time: float = 2.0):
    return fmpy.simulate_fmu(str(fmu), fmi_type=fmi_type, stop_time=stop_time, output_interval=0.01,
                             relative_tolerance=1e-8, start_values={"V": speed}, output=STATES)


# Decaying shimmy over 2 s; growing shimmy over 0.5 s (psi 0.05 -> 0.11 rad): later the wheel
# swings round through whole turns and the runs part by their own tolerances.
@pytest.mark.parametrize("speed, stop_time", [(3.0, 2.0), (20.0, 0.5)])
def test_co_simulation_matches_model_exchange(trailing_wheel_fmu: Path, speed: float, stop_time: float) -> None:
    """Same output grid, both at rtol 1e-8 and absolute 1e-8 * nominal (fmpy's CVode on ME,
    CVODE in fmi2DoStep on CS): each state agrees to 1e-5 of its largest magnitude."""
    cs = run(trailing_wheel_fmu, "CoSimulation", speed, stop_time)
    me = run(trailing_wheel_fmu, "ModelExchange", speed, stop_time)
    assert np.array_equal(cs["time"], me["time"])
    for name in STATES:
        scale = np.abs(me[name]).max()
        error = np.abs(cs[name] - me[name]).max() / scale
        assert error < 1e-5, (name, error)


def test_co_simulation_honours_the_speed(trailing_wheel_fmu: Path) -> None:
    """A start value of V reaches the integrator inside the FMU: at 3 m/s (below the first
    closed-form critical speed; slowest mode exp(-1.1 t)) the yaw decays from 0.05 rad by more
    than 5x in 2 s, at 20 m/s (between the two) it grows by more than 10x."""
    final = {v: abs(run(trailing_wheel_fmu, "CoSimulation", v)["psi"][-20:]).max() for v in (3.0, 20.0)}
    assert final[3.0] < 0.05 / 5 and final[20.0] > 0.05 * 10, final


@pytest.mark.parametrize("name", sorted(embedded_fmus()))
def test_every_embedded_fmu_offers_both_interfaces_and_validates(name: str) -> None:
    """One binary, two interfaces: the same modelIdentifier and capabilities, and fmpy's
    validation (schema, structure, naming) passes with both present."""
    path = embedded_fmus()[name]
    md = fmpy.read_model_description(str(path))
    me, cs = md.modelExchange, md.coSimulation
    assert me is not None and cs is not None
    assert cs.modelIdentifier == me.modelIdentifier == name
    assert cs.providesDirectionalDerivative == me.providesDirectionalDerivative
    assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert validate_fmu(str(path)) == []
