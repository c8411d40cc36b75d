"""fmubif's FMUs keep every promise of their model description (issue 18).

- providesDirectionalDerivative="true": every continuous output, not only the derivatives, is
  an unknown of fmi2GetDirectionalDerivative, exactly (the gear's outputs against central
  differences, as tests/test_nose_gear_jacobian.py checks its derivatives); what the standard
  does not make an unknown or a known is refused.
- No C++ exception leaves the FMU: the Thrower fixture throws in each kind of entry point and
  its host survives (tests/fixtures/thrower_fmu.py).
- A serialized FMU state is checked: corrupted, truncated or foreign bytes give fmi2Error and
  leave the instance as it was.
- The GUID is a hash of the whole model description (but the GUID itself).
- The state machine: before initialisation nothing calculated is read; inputs only until
  termination (the call-by-call table of both interfaces: fmu_src/tests/test_fmi2_modes.cpp).
- fmpy's own simulator, Model Exchange and Co-Simulation, agrees with fmubif's time-domain runs
  on every shipped FMU.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from ctypes import POINTER, c_double
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fixtures.thrower_fmu import SCENARIOS, thrower_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model

from harness.cosim import CoSimulation
from harness.errors import FmiCallError
from harness.fmi.embedded import embedded_fmu, embedded_fmus
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem
from harness.settle import SettleOptions, settle
from harness.timedomain import IntegratorOptions, simulate

TESTS = Path(__file__).parent
CACHE = TESTS / ".cache"
EPS = np.finfo(float).eps
SHIPPED = ["NoseGear", "NoseGearModes10", "TrailingWheel", "TrailingWheelDeg"]


def test_every_shipped_fmu_is_checked():
    assert sorted(embedded_fmus()) == SHIPPED


# ---- directional derivatives of the outputs -------------------------------------------------

def continuous_outputs(model: FmuModel) -> list[str]:
    return [u.variable.name for u in model.model_description.outputs if u.variable.variability == "continuous"]


def output_rows(model: FmuModel, system: FmuSystem, x: np.ndarray, p: np.ndarray, outputs: list[str]) -> np.ndarray:
    """d(outputs)/d(states, V, Fz) at (x, p) from fmi2GetDirectionalDerivative, one column a call."""
    unknowns = model.value_references(outputs)
    knowns = model.value_references([*system.state_names, *system.parameter_names])
    system.outputs(x, p, outputs)  # the FMU at (x, p)
    return np.array([model.directional_derivative(unknowns, [k], [1.0]) for k in knowns]).T


def central_rows(system: FmuSystem, x: np.ndarray, p: np.ndarray, outputs: list[str],
                 nominal_p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same by fourth-order central differences with the harness's step h_j = cbrt(eps)
    max(|v_j|, nominal_j) (second order would err by ~(h/L)^2 ~ 1e-7 where a tire quantity
    curves, near the peak of its load law); and h."""
    v = np.concatenate([x, p])
    h = np.cbrt(EPS) * np.maximum(np.abs(v), np.concatenate([system.nominals, nominal_p]))

    def at(j: int, s: float) -> np.ndarray:
        w = v.copy()
        w[j] += s * h[j]
        return system.outputs(w[:x.size], w[x.size:], outputs)

    rows = np.empty((len(outputs), v.size))
    for j in range(v.size):
        rows[:, j] = (8 * (at(j, 1) - at(j, -1)) - (at(j, 2) - at(j, -2))) / (12 * h[j])
    return rows, h


def output_noise(system: FmuSystem, x: np.ndarray, p: np.ndarray, outputs: list[str]) -> np.ndarray:
    """How much each output at (x, p) changes when the FMU's solve starts from nearby states
    (x +- 1e-4 and 1e-3 nominals first), as tests/test_nose_gear_jacobian.py measures f's."""
    y0 = system.outputs(x, p, outputs)
    spread = np.zeros(len(outputs))
    for s in (1e-4, -1e-4, 1e-3, -1e-3):
        system.outputs(x + s * system.nominals, p, outputs)
        spread = np.maximum(spread, np.abs(system.outputs(x, p, outputs) - y0))
    return np.maximum(spread, EPS * np.abs(y0))


def output_errors(J: np.ndarray, Jfd: np.ndarray, h: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Per output: the worst change mispredicted over one column's step, |J - Jfd| h, relative to
    the largest change the row predicts, max |J| h (the outputs have units of their own and
    some are zero at rest, so a row is judged against itself), or to the differences'
    round-off over 1e-6, as the derivative test's floor: the fourth-order quotient carries
    (16 + 2) delta / 12 h of noise, doubled since delta is sampled at four warm starts only."""
    return np.max(np.abs(J - Jfd) * h, axis=1) / np.maximum(np.max(np.abs(J) * h, axis=1), 3 * delta / 1e-6)


def perturbed(system: FmuSystem, x: np.ndarray, size: float) -> np.ndarray:
    """x moved by `size` nominals in a fixed pattern (every state, rates and tire states too)."""
    return x + size * system.nominals * np.sin(1.0 + 1.7 * np.arange(x.size))


@pytest.mark.parametrize("name", ["NoseGear", "NoseGearModes10"])
def test_gear_outputs_have_exact_directional_derivatives(name):
    """Every continuous output w.r.t. every state and the inputs V, Fz: the exact rows (tangents
    of the gear's measures through the constraint solve) against central differences, at a
    perturbed, moving state at V = 25 m/s, Fz = 20 kN (NoseGear also at its settled equilibrium)."""
    with FmuModel(embedded_fmu(name)) as model:
        system = FmuSystem(model, ["V", "Fz"])
        outputs = continuous_outputs(model)
        assert len(outputs) == 11 and "out_newton_iterations" not in outputs  # a diagnostic, no output
        p = np.array([25.0, 20e3])
        # 0.01 nominals: the tire stays loaded (a tenth lifts it, and its load law goes flat)
        points = {"perturbed, moving": perturbed(system, system.start_state(p), 0.01)}
        if name == "NoseGear":
            points["settled"] = settle(system, p, options=SettleOptions(t_max=0.0)).x
        nominal_p = np.array([b.nominal for b in system.bindings])
        for where, x in points.items():
            J = output_rows(model, system, x, p, outputs)
            Jfd, h = central_rows(system, x, p, outputs, nominal_p)
            errors = output_errors(J, Jfd, h, output_noise(system, x, p, outputs))
            print(f"{name}, {where}: worst output {outputs[int(np.argmax(errors))]} {errors.max():.2e}; "
                  + ", ".join(f"{o} {e:.1e}" for o, e in zip(outputs, errors)))
            bad = {o: float(e) for o, e in zip(outputs, errors) if not e < 1e-6}
            assert not bad, f"{where}: exact vs central differences: {bad}"


def refused(call) -> str:
    with pytest.raises(FMICallException) as info:
        call()
    assert info.value.status == 3  # fmi2Error
    return str(info.value)


def test_directional_derivative_refuses_what_the_standard_does_not_define():
    """Unknowns are derivatives and continuous outputs, knowns states and inputs: a constant
    output, a state as unknown, a parameter as known after initialisation are refused, with
    the reason in the log."""
    with FmuModel(embedded_fmu("NoseGear")) as model:
        system = FmuSystem(model, ["V", "Fz"])
        p = np.array([10.0, 20e3])
        system.f(system.start_state(p), p)
        vr = dict(zip(model.variables, model.value_references(list(model.variables))))
        cases = {"size_bodies": ("size_bodies", "steering_angle"),   # a constant output
                 "stroke": ("stroke", "steering_angle"),             # a state is no unknown
                 "damper_scale": ("out_tire_Fy", "damper_scale"),    # a parameter is no known now
                 "out_newton_iterations": ("out_newton_iterations", "V")}  # a diagnostic, no output
        for culprit, (unknown, known) in cases.items():
            with pytest.raises(FmiCallError) as info:
                model.directional_derivative([vr[unknown]], [vr[known]], [1.0])
            assert f"{culprit} is not a" in str(info.value)


# ---- no exception leaves the FMU ------------------------------------------------------------

@pytest.fixture(scope="module")
def thrower() -> Path:
    return thrower_fmu(CACHE)


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_an_exception_in_the_fmu_never_reaches_the_host(thrower, scenario):
    """Each kind of entry point throws (std::runtime_error, std::bad_alloc, or an int) in a host
    process of its own: the call returns fmi2Error with the exception's message, the instance is
    in the Error state, fmi2Reset brings it back; the host lives on (no std::terminate)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(TESTS.parent)])}
    run = subprocess.run([sys.executable, "-m", "fixtures.thrower_fmu", str(thrower), scenario],
                         capture_output=True, text=True, timeout=120, env=env, cwd=TESTS)
    assert run.returncode == 0, f"exit {run.returncode}\n{run.stdout}\n{run.stderr[-3000:]}"
    assert f"survived: {scenario}" in run.stdout


# ---- serialized FMU states ------------------------------------------------------------------

# The messages of every Direct instance: fmpy's logger proxy has one process-global target (the
# last instance's logger), so all of them write here.
LOG: list[str] = []


class Direct:
    """A Model Exchange instance through fmpy; its messages go to LOG."""

    def __init__(self, path: Path) -> None:
        md = fmpy.read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = md.numberOfContinuousStates
        self.fmu = FMU2Model(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                             modelIdentifier=md.modelExchange.modelIdentifier, instanceName="direct")
        self.fmu.instantiate(callbacks=callbacks(LOG))

    def initialize(self) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()

    def states(self) -> np.ndarray:
        x = np.zeros(self.n)
        self.fmu.getContinuousStates(x.ctypes.data_as(POINTER(c_double)), self.n)
        return x

    def nominals(self) -> np.ndarray:
        x = np.zeros(self.n)
        self.fmu.getNominalsOfContinuousStates(x.ctypes.data_as(POINTER(c_double)), self.n)
        return x

    def derivatives(self, x: np.ndarray) -> np.ndarray:
        x, dx = np.ascontiguousarray(x, dtype=float), np.zeros(self.n)
        self.fmu.setContinuousStates(x.ctypes.data_as(POINTER(c_double)), self.n)
        self.fmu.getDerivatives(dx.ctypes.data_as(POINTER(c_double)), self.n)
        return dx

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


_KEEP_ALIVE: list = []


def callbacks(log: list[str]):
    """FMI callbacks collecting the FMU's messages in `log` (kept alive for the session: the
    proxy's target may be called after the instance is gone)."""
    from ctypes import byref

    from fmpy.fmi2 import (addLoggerProxy, calloc, fmi2CallbackAllocateMemoryTYPE,
                           fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE, free)
    logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message: log.append(message.decode()))
    cb = fmi2CallbackFunctions(logger=logger, allocateMemory=fmi2CallbackAllocateMemoryTYPE(calloc),
                               freeMemory=fmi2CallbackFreeMemoryTYPE(free))
    addLoggerProxy(byref(cb))
    _KEEP_ALIVE.append((cb, logger))
    return cb


def test_serialized_state_round_trip_and_checks(trailing_wheel_fmu):
    """A state serialized, changed and deserialized comes back; corrupted (a flipped bit, in the
    header or in a value), truncated, extended or foreign bytes (TrailingWheelDeg: the same
    number of variables, another GUID) are refused with a reason, and the instance is left as it
    was: same states, same derivatives, still in Continuous-Time Mode."""
    me, other = Direct(trailing_wheel_fmu), Direct(embedded_fmu("TrailingWheelDeg"))
    try:
        for d in (me, other):
            d.initialize()
        assert len(me.vr) == len(other.vr)
        x = np.array([0.02, -0.3, 150.0])
        dx = me.derivatives(x)
        state = me.fmu.getFMUstate()
        good = me.fmu.serializeFMUstate(state)
        me.derivatives(np.zeros(3))
        me.fmu.setFMUstate(me.fmu.deSerializeFMUstate(good))
        np.testing.assert_array_equal(me.states(), x)
        np.testing.assert_array_equal(me.derivatives(x), dx)

        def flipped(at: int) -> bytes:
            b = bytearray(good)
            b[at] ^= 0x10
            return bytes(b)

        value_at = len(good) - 8 - 8 * 14  # inside the values (15 doubles before the checksum)
        foreign = other.fmu.serializeFMUstate(other.fmu.getFMUstate())
        bad = {"truncated": (good[:-8], "truncated"), "too short": (good[:20], "too few"),
               "extended": (good + b"\0" * 8, "extended"), "header bit": (flipped(9), "version"),
               "value bit": (flipped(value_at), "checksum"), "checksum bit": (flipped(len(good) - 3), "checksum"),
               "foreign": (foreign, "another model"), "not a state": (b"x" * len(good), "not an fmubif")}
        me.derivatives(x)
        for what, (data, reason) in bad.items():
            LOG.clear()
            refused(lambda: me.fmu.deSerializeFMUstate(data))
            assert any(reason in m for m in LOG), (what, LOG)
            np.testing.assert_array_equal(me.states(), x)  # the instance as it was ...
            np.testing.assert_array_equal(me.derivatives(x), dx)  # ... and in Continuous-Time Mode
        # A state deserialized into a reused one: refused bytes leave that one untouched too.
        kept = me.fmu.deSerializeFMUstate(good)
        refused(lambda: me.fmu.deSerializeFMUstate(good[:-1], kept))
        me.derivatives(np.zeros(3))
        me.fmu.setFMUstate(kept)
        np.testing.assert_array_equal(me.states(), x)
    finally:
        me.close()
        other.close()


def test_gear_state_carries_its_solver_memory(gear_fmu):
    """NoseGear's serialized state holds the constraint solver's configuration too (its
    internal state): restored, the next derivative call needs no Newton iteration."""
    g = Direct(gear_fmu)
    try:
        g.initialize()
        x0, nominals = g.states(), g.nominals()
        x = x0 + 0.01 * nominals * np.sin(np.arange(g.n))
        g.derivatives(x)
        data = g.fmu.serializeFMUstate(g.fmu.getFMUstate())
        g.derivatives(x0 + 0.3 * nominals * np.cos(np.arange(g.n)))
        assert g.fmu.getReal([g.vr["out_newton_iterations"]])[0] > 1
        g.fmu.setFMUstate(g.fmu.deSerializeFMUstate(data))
        g.derivatives(x)
        assert g.fmu.getReal([g.vr["out_newton_iterations"]])[0] <= 1
        refused(lambda: g.fmu.deSerializeFMUstate(data[:-16]))
    finally:
        g.close()


# ---- the GUID -------------------------------------------------------------------------------

def fnv1a(data: bytes, h: int = 14695981039346656037) -> int:
    for byte in data:
        h = ((h ^ byte) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def description_hash(xml: bytes) -> str:
    """fmubif's GUID of a model description: FNV-1a over the text with guid="" (two passes, the
    second seeded by the first), written as a GUID."""
    text = re.sub(rb'guid="\{[0-9a-f-]+\}"', b'guid=""', xml, count=1)
    a = fnv1a(text)
    b = fnv1a(text, a ^ 0x9E3779B97F4A7C15)
    return f"{{{a >> 32:08x}-{(a >> 16) & 0xFFFF:04x}-{a & 0xFFFF:04x}-{b >> 48:04x}-{b & 0xFFFFFFFFFFFF:012x}}}"


@pytest.mark.parametrize("name", SHIPPED)
def test_guid_is_a_hash_of_the_whole_model_description(name):
    """Start values, ranges, units, descriptions, capabilities: everything in the description
    but the GUID goes into it (changing one of them in C++ changes the GUID:
    fmu_src/tests/test_fmi2_wrapper.cpp)."""
    with zipfile.ZipFile(embedded_fmu(name)) as zf:
        xml = zf.read("modelDescription.xml")
    assert fmpy.read_model_description(str(embedded_fmu(name))).guid == description_hash(xml)


# ---- modes ----------------------------------------------------------------------------------

def test_nothing_calculated_is_read_before_initialisation_and_inputs_stop_at_termination(gear_fmu):
    """fmi2GetReal in Instantiated is refused (no fake 0 for a calculated output); in
    Initialization Mode an output is computed from the start values; an input may be set in
    Continuous-Time Mode, not after fmi2Terminate."""
    g = Direct(gear_fmu)
    y, V = g.vr["out_tire_Fz"], g.vr["V"]
    LOG.clear()
    refused(lambda: g.fmu.getReal([y]))
    assert any("not allowed in Instantiated" in m for m in LOG)
    g.fmu.setupExperiment(startTime=0.0)
    g.fmu.enterInitializationMode()
    Fz_tire = g.fmu.getReal([y])[0]
    assert Fz_tire > 20e3  # the airframe's load and the gear's weight, at the start values
    refused(lambda: g.fmu.getReal([V]))  # an input: not among what Initialization Mode reads
    g.fmu.exitInitializationMode()
    g.fmu.newDiscreteStates()
    g.fmu.enterContinuousTimeMode()
    refused(g.fmu.enterContinuousTimeMode)
    g.fmu.setReal([V], [12.0])
    g.fmu.terminate()
    refused(lambda: g.fmu.setReal([V], [13.0]))
    assert g.fmu.getReal([V]) == [12.0]
    g.fmu.freeInstance()


# ---- fmpy's simulator against fmubif's time-domain runs -------------------------------------

# name -> (simulated seconds, start values: a kick and the inputs, fmpy's CVode rtol, fmubif's
# BDF rtol). The gears run hundredths of a second: fmpy's CVode forms each Jacobian from 66 or
# 146 derivative calls, and the first milliseconds (the kick rings the kHz modes) cost the most.
KICK = {"steering_angle": 0.01, "V": 10.0, "Fz": 20e3}
RUNS = {
    "TrailingWheel": (1.0, {}, 1e-10, 1e-10),
    "TrailingWheelDeg": (1.0, {}, 1e-10, 1e-10),
    "NoseGear": (0.05, KICK, 1e-8, 1e-9),
    "NoseGearModes10": (0.01, KICK, 1e-8, 1e-9),
}
# Both hosts integrate the same equations through the same FMU, so they differ by integration
# error only; the bounds are fractions of each state's scale (max(max |x_i|, nominal_i) over the
# run), at 21 output points. Model Exchange: fmpy's CVode (BDF, atol rtol x nominal) accumulates
# a global error of some hundred rtol on these oscillating runs (measured against runs 100 times
# tighter: 150 rtol TrailingWheel over 1 s, 83 and 530 rtol NoseGear over 0.05 and 0.1 s, 310
# rtol NoseGearModes10 over 0.02 s, always in a rate); fmubif's scipy BDF is within 2e-8 (the
# gears at rtol 1e-9, the wheels at 1e-10). Bound: 5000 fmpy rtol, a margin of 9 or more. Co-Simulation: both hosts drive the one
# CVODE inside the FMU with the same calls, and agree to round-off (measured 2e-16 to 3e-15);
# bound 1e-10. A host that set a value in the wrong mode, skipped the event iteration or read the
# wrong references would be off by the kick itself, order 1.
ME_AGREE_PER_RTOL = 5000.0
CS_AGREE = 1e-10


def state_scale(x: np.ndarray, nominals: np.ndarray) -> np.ndarray:
    return np.maximum(np.max(np.abs(x), axis=1), nominals)


@pytest.mark.parametrize("name", SHIPPED)
def test_fmpy_model_exchange_agrees_with_fmubif_simulate(name):
    """fmpy.simulate_fmu on Model Exchange (its CVode) against harness.timedomain.simulate (scipy's
    BDF on fmubif's exact Jacobian), the same kick, every state at 21 points."""
    t_end, start, rtol, ours_rtol = RUNS[name]
    path = embedded_fmu(name)
    grid = np.linspace(0.0, t_end, 21)
    inputs = [n for n in ("V", "Fz") if n in start]
    with FmuModel(path, start_values=start) as model:
        system = FmuSystem(model, inputs)
        p = np.array([start[n] for n in inputs])
        ours = simulate(system, system.start_state(p), p, t_end, t_eval=grid,
                        options=IntegratorOptions(rtol=ours_rtol, atol=1e-2 * ours_rtol))
        names, nominals = system.state_names, system.nominals
    assert ours.success, ours.message
    theirs = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=t_end, output_interval=t_end / 20,
                               relative_tolerance=rtol, start_values=start, output=names)
    np.testing.assert_allclose(theirs["time"], grid, rtol=0, atol=1e-12)
    x = np.array([theirs[n] for n in names])
    error = np.max(np.abs(x - ours.x), axis=1) / state_scale(ours.x, nominals)
    print(f"{name}: fmpy ME (rtol {rtol:g}) vs fmubif simulate over {t_end} s: worst {names[int(np.argmax(error))]} "
          f"{error.max():.1e} = {error.max() / rtol:.0f} rtol")
    assert error.max() < ME_AGREE_PER_RTOL * rtol


@pytest.mark.parametrize("name", SHIPPED)
def test_fmpy_co_simulation_agrees_with_fmubif_cosimulation(name):
    """fmpy.simulate_fmu on Co-Simulation against harness.cosim.CoSimulation: the same FMU's
    fmi2DoStep on the same communication grid at rtol 1e-8, every state at 21 points."""
    t_end, start, _, _ = RUNS[name]
    path = embedded_fmu(name)
    md = fmpy.read_model_description(str(path))
    names = [u.variable.derivative.name for u in md.derivatives]
    nominals = np.array([float(u.variable.derivative.nominal or 1.0) for u in md.derivatives])
    dt = t_end / 20
    with CoSimulation(path, start, names, dt, tolerance=1e-8) as run:
        run.advance(t_end)
        ours_t, ours = run.t, run.y
    theirs = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=t_end, output_interval=dt,
                               relative_tolerance=1e-8, start_values=start, output=names)
    np.testing.assert_allclose(theirs["time"], ours_t, rtol=0, atol=1e-12)
    x = np.array([theirs[n] for n in names])
    error = np.max(np.abs(x - ours), axis=1) / state_scale(ours, nominals)
    print(f"{name}: fmpy CS vs fmubif CoSimulation over {t_end} s: worst {names[int(np.argmax(error))]} {error.max():.1e}")
    assert error.max() < CS_AGREE
