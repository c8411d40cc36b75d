"""NoseGear.fmu (flexible cylinder, piston and torque links) through FMI 2.0 Model Exchange.

The gear's contract: the position constraints hold to 1e-10 after every derivative call; the
static stroke equals the hand calculation from the gas law and the loads; fmpy's validation
passes; harness.settle finds the equilibrium at V = 10 m/s, Fz = 20 kN; a failed constraint
solve is an fmi2Error naming the constraint, never a wrong number. The flexible modes of the
settled gear with 0 and 10 normal modes per body: tests/test_nose_gear_modes.py. See
fmu_src/models/nose_gear/README.md for the hand calculations.
"""
from __future__ import annotations

import math
from ctypes import POINTER, byref, c_double
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Model, addLoggerProxy, calloc, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       free)
from fmpy.validation import validate_fmu

_KEEP_ALIVE: list = []


def logging_callbacks(messages: list[str]) -> fmi2CallbackFunctions:
    """FMI callbacks that collect the FMU's messages. fmpy's native proxy (which formats the
    variadic message) has one process-global target, which every instantiation re-targets; the
    callbacks therefore stay alive for the whole session, so that no later FMU logs into a freed one."""
    def logger(component, instance, status, category, message):
        messages.append(message.decode("utf-8", "replace") if message else "")

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    _KEEP_ALIVE.append((callbacks, logger))
    return callbacks


class Gear:
    """A thin low-level handle: set states, get derivatives and outputs; captures the log."""

    def __init__(self, path: Path, start: dict[str, float] | None = None) -> None:
        self.md = fmpy.read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.start = {v.name: float(v.start) for v in self.md.modelVariables if v.start is not None}
        self.names = [u.variable.derivative.name for u in self.md.derivatives]
        self.n = len(self.names)
        self.index = {name: i for i, name in enumerate(self.names)}
        self.nominal = np.array([float(u.variable.derivative.nominal or 1.0) for u in self.md.derivatives])
        self.messages: list[str] = []
        self.dir = fmpy.extract(str(path))
        self.fmu = FMU2Model(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.modelExchange.modelIdentifier,
                             instanceName="gear")
        self.fmu.instantiate(loggingOn=False, callbacks=logging_callbacks(self.messages))
        self.fmu.setupExperiment(startTime=0.0)
        if start:
            self.fmu.setReal([self.vr[k] for k in start], list(start.values()))
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.fmu.enterContinuousTimeMode()
        x = np.zeros(self.n)
        self.fmu.getContinuousStates(x.ctypes.data_as(POINTER(c_double)), self.n)
        self.x0 = x

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()

    def tunable(self, **values: float) -> None:
        self.fmu.enterEventMode()
        self.fmu.setReal([self.vr[k] for k in values], list(values.values()))
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()

    def inputs(self, **values: float) -> None:
        self.fmu.setReal([self.vr[k] for k in values], list(values.values()))

    def f(self, x: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        self.fmu.setContinuousStates(x.ctypes.data_as(POINTER(c_double)), self.n)
        dx = np.zeros(self.n)
        self.fmu.getDerivatives(dx.ctypes.data_as(POINTER(c_double)), self.n)
        return dx

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.vr[k] for k in names])

    def jac(self, x: np.ndarray) -> np.ndarray:
        J = np.zeros((self.n, self.n))
        for j in range(self.n):
            h = 1e-6 * max(self.nominal[j], abs(x[j]))
            e = np.zeros(self.n)
            e[j] = h
            J[:, j] = (self.f(x + e) - self.f(x - e)) / (2 * h)
        return J

    def equilibrium(self, x: np.ndarray, tol: float = 1e-10) -> np.ndarray:
        """Newton from x, the step halved while it leaves the gear's range or does not help."""
        x = np.array(x, dtype=float)
        r = self.f(x)
        for _ in range(40):
            if np.max(np.abs(r)) < tol:
                return x
            step = np.linalg.solve(self.jac(x), -r)
            for _ in range(20):
                try:
                    r_new = self.f(x + step)
                except FMICallException:
                    step /= 2
                    continue
                if np.linalg.norm(r_new) < np.linalg.norm(r):
                    break
                step /= 2
            x, r = x + step, r_new
        raise AssertionError(f"no equilibrium: residual {np.max(np.abs(self.f(x))):.3g}")


@pytest.fixture
def gear(gear_fmu):
    g = Gear(gear_fmu)
    yield g
    g.close()


def hand_masses(p: dict[str, float]) -> dict[str, float]:
    def tube(rho, D, t, L):
        return rho * math.pi / 4 * (D**2 - (D - 2 * t) ** 2) * L
    return {
        "cylinder": tube(p["steel_density"], p["cylinder_diameter"], p["cylinder_wall"], p["cylinder_length"]),
        "piston": tube(p["steel_density"], p["piston_diameter"], p["piston_wall"], p["piston_length"]),
        "link": p["aluminium_density"] * p["link_width"] * p["link_thickness"] * p["link_length"],
    }


def hand_stroke(p: dict[str, float], Fz: float) -> float:
    """Gas law p0 A (V0/(V0 - A s))^n = load on the gas: Fz plus the weight above the gas spring
    (airframe, cylinder, collar and one torque link: the symmetric scissor puts the upper link's
    weight on the cylinder side and the lower link's on the piston side)."""
    m = hand_masses(p)
    W = Fz + p["g"] * (p["airframe_mass"] + m["cylinder"] + p["collar_mass"] + m["link"])
    return p["gas_V0"] / p["gas_area"] * (1 - (p["gas_p0"] * p["gas_area"] / W) ** (1 / p["gas_n"]))


def test_fmpy_validation_passes(gear_fmu):
    assert validate_fmu(str(gear_fmu)) == []


def test_interface_and_model_size(gear):
    """States: airframe height, steering, stroke, then each flexible body's modal coordinates
    (named after it, 1-based), their rates in the same order, the two tire states."""
    modal = [f"{b}.eta[{k}]" for b, n in (("cylinder", 12), ("piston", 11), ("upper_link", 4), ("lower_link", 2))
             for k in range(1, n + 1)]
    rates = [name.replace(".eta[", ".eta_rate[") for name in modal]
    assert gear.names == (["airframe_z", "steering_angle", "stroke"] + modal
                          + ["airframe_z_rate", "steering_rate", "stroke_rate"] + rates + ["tire_Fy_lag", "tire_Mz_lag"])
    sizes = gear.get("size_bodies", "size_coordinates", "size_constraints",
                     "size_independent_coordinates", "size_independent_states", "size_modal_coordinates",
                     "n_normal_modes")
    assert sizes == [8, 85, 53, 32, 66, 29, 0]
    assert 85 - 53 == 32 and 2 * 32 + 2 == gear.n
    causality = {v.name: (v.causality, v.variability) for v in gear.md.modelVariables}
    assert causality["V"] == ("input", "continuous") and causality["Fz"] == ("input", "continuous")
    assert causality["damper_scale"] == ("parameter", "tunable")
    assert causality["Cfa"] == ("parameter", "tunable")
    assert causality["trail"] == ("parameter", "fixed")
    assert causality["modal_damping"] == ("parameter", "fixed")
    assert causality["n_normal_modes"] == ("output", "constant")
    assert "der(piston.eta[3])" in gear.vr and "piston.eta_rate[3]" in gear.vr
    for removed in ("k_yaw", "c_yaw", "k_bend", "c_bend", "strut_bending", "piston_yaw"):
        assert removed not in gear.vr


def test_constraints_hold_after_every_derivative_call(gear):
    rng = np.random.default_rng(1)
    scale = np.array([{"airframe_z": 0.02, "steering_angle": 0.3, "stroke": 0.1, "airframe_z_rate": 1,
                       "steering_rate": 5, "stroke_rate": 1, "tire_Fy_lag": 2000, "tire_Mz_lag": 200}.get(n, 0.0)
                      for n in gear.names])
    modal = scale == 0  # deformations of a few mm, vibrating at 100 rad/s (the nominal values)
    scale[modal] = 3 * gear.nominal[modal]
    worst, iterations = 0.0, []
    for k in range(300):
        x = gear.x0 + scale * rng.uniform(-1, 1, gear.n) * (k % 3 + 1) / 3
        dx = gear.f(x)
        residual, it = gear.get("out_max_constraint_residual", "out_newton_iterations")
        assert np.all(np.isfinite(dx))
        worst = max(worst, residual)
        iterations.append(it)
    print(f"max constraint residual {worst:.2e}, Newton iterations {min(iterations)}..{max(iterations)}")
    assert worst < 1e-10
    # and along a simulated touchdown with a steering disturbance
    result = fmpy.simulate_fmu(str(gear.dir), fmi_type="ModelExchange", stop_time=0.5, output_interval=1e-3,
                               start_values={"steering_angle": 0.1, "stroke": 0.2},
                               output=["out_max_constraint_residual", "out_steering_angle"])
    print(f"simulation: max constraint residual {result['out_max_constraint_residual'].max():.2e}")
    assert result["out_max_constraint_residual"].max() < 1e-10
    assert abs(result["out_steering_angle"][-1]) < 0.1


def lateral(gear: Gear, x: np.ndarray) -> float:
    """The largest lateral quantity of a state: steering, tire states, torsion, lateral bending."""
    gear.f(x)
    i = gear.index
    return max(np.max(np.abs(x[[i["steering_angle"], i["tire_Fy_lag"], i["tire_Mz_lag"]]])),
               *np.abs(gear.get("out_piston_yaw", "out_strut_bending")))


def test_static_stroke_matches_gas_law(gear, gear_fmu):
    """The rigid gear's gas balance. Without trail it holds to round-off; with the default trail
    the tire load behind the axis bends the strut fore and aft, the bearings' reactions then act on
    slightly sloped curves and the stroke is measured along the bent axis: 1.3e-5 m less at
    20 kN (fmu_src/tests/test_mbs_nose_gear.cpp), so 3e-5 m here."""
    straight = Gear(gear_fmu, start={"trail": 0.0})
    try:
        straight.inputs(Fz=20e3, V=10.0)
        x = straight.equilibrium(straight.x0)
        assert x[straight.index["stroke"]] == pytest.approx(hand_stroke(straight.start, 20e3), abs=1e-9)
    finally:
        straight.close()
    s = gear.index["stroke"]
    for Fz in (5e3, 20e3, 40e3):
        gear.inputs(Fz=Fz, V=10.0)
        x0 = gear.x0.copy()
        x0[s] = 0.2  # stroke: start away from the answer
        x = gear.equilibrium(x0)
        expected = hand_stroke(gear.start, Fz)
        print(f"Fz = {Fz:.0f} N: stroke {x[s]:.9f} m, hand {expected:.9f} m, difference {x[s] - expected:.1e}")
        assert x[s] == pytest.approx(expected, abs=3e-5)
        assert lateral(gear, x) < 1e-9  # symmetric: no lateral motion
    assert hand_stroke(gear.start, 20e3) == pytest.approx(0.30, abs=0.02)


def test_harness_settle_finds_equilibrium(gear_fmu):
    """At V = 10 m/s, Fz = 20 kN: from the FMU's start values (the static equilibrium at rest,
    so the touchdown simulation settles at once), and by Newton from a disturbed state. A
    touchdown simulated from the disturbance would cost ~20 s per simulated second (the
    structural modes ring at 30-60 Hz with 1.5-3.5 % damping), so the disturbed case skips it."""
    settle_module = pytest.importorskip("harness.settle")
    from harness.fmi.fmu import FmuModel
    from harness.fmi.system import FmuSystem

    with FmuModel(gear_fmu) as model:
        system = FmuSystem(model, ["V", "Fz"])
        p = {v.name: float(v.start) for v in model.model_description.modelVariables if v.start is not None}
        names = list(system.state_names)
        plain = settle_module.settle(system, np.array([10.0, 20e3]))
        assert plain.success and plain.settled, plain.message
        x0 = system.start_state(np.array([10.0, 20e3]))
        x0[names.index("steering_angle")] = 0.05   # steering disturbance
        x0[names.index("stroke")] -= 0.05
        result = settle_module.settle(system, np.array([10.0, 20e3]), x0=x0,
                                      options=settle_module.SettleOptions(t_max=0.0))
        assert result.success, result.message
        for r in (plain, result):
            x = dict(zip(names, r.x))
            print(f"settle: {r.message}; stroke {x['stroke']:.6f} m, steering {x['steering_angle']:.2e} rad")
            assert x["stroke"] == pytest.approx(hand_stroke(p, 20e3), abs=3e-5)  # see test_static_stroke_matches_gas_law
            assert abs(x["steering_angle"]) < 1e-6


def test_failed_solve_is_an_error_with_the_constraint(gear_fmu):
    messages: list[str] = []
    callbacks = logging_callbacks(messages)
    md = fmpy.read_model_description(str(gear_fmu))
    fmu = FMU2Model(guid=md.guid, unzipDirectory=fmpy.extract(str(gear_fmu)), modelIdentifier="NoseGear",
                    instanceName="gear")
    fmu.instantiate(loggingOn=False, callbacks=callbacks)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    n = len(md.derivatives)
    stroke = [u.variable.derivative.name for u in md.derivatives].index("stroke")
    x = np.zeros(n)
    fmu.getContinuousStates(x.ctypes.data_as(POINTER(c_double)), n)
    good = x.copy()
    bad = x.copy()
    bad[stroke] = -0.5  # extended beyond the reach of the torque links: no configuration exists
    fmu.setContinuousStates(bad.ctypes.data_as(POINTER(c_double)), n)
    dx = np.zeros(n)
    with pytest.raises(FMICallException):
        fmu.getDerivatives(dx.ctypes.data_as(POINTER(c_double)), n)
    logged = " ".join(messages)
    print(logged)
    assert "position solve failed after" in logged and "Newton iterations" in logged
    assert "residual" in logged and ("link" in logged or "bearing" in logged or "hinge" in logged)
    # a valid state afterwards is solved again (warm start rebuilt from the nominal layout)
    fmu.setContinuousStates(good.ctypes.data_as(POINTER(c_double)), n)
    fmu.getDerivatives(dx.ctypes.data_as(POINTER(c_double)), n)
    assert np.max(np.abs(dx)) < 1e-6
    fmu.terminate()
    fmu.freeInstance()


def test_fmu_state_round_trip_keeps_the_warm_start(gear):
    x = gear.x0.copy()
    x[gear.index["steering_angle"]] = 0.05
    dx = gear.f(x)
    state = gear.fmu.getFMUstate()
    moved = x.copy()
    moved[gear.index["steering_angle"]] += 0.3
    moved[gear.index["stroke"]] -= 0.05
    moved[gear.index["cylinder.eta[1]"]] += 2 * gear.nominal[gear.index["cylinder.eta[1]"]]
    gear.f(moved)  # move the warm start elsewhere
    gear.fmu.setFMUstate(state)
    x_back = np.zeros(gear.n)
    gear.fmu.getContinuousStates(x_back.ctypes.data_as(POINTER(c_double)), gear.n)
    assert np.array_equal(x_back, x)
    assert np.allclose(gear.f(x), dx, rtol=1e-12, atol=1e-9)
    assert gear.get("out_newton_iterations")[0] <= 1  # restored q is already the solution
    gear.fmu.freeFMUstate(state)


def test_derivative_calls_are_cheap(gear):
    import time
    rng = np.random.default_rng(2)
    start = time.perf_counter()
    for _ in range(1000):
        gear.f(gear.x0 + 1e-4 * rng.standard_normal(gear.n))
    per_call = (time.perf_counter() - start) / 1000
    print(f"{per_call * 1e3:.3f} ms per derivative call")
    assert per_call < 0.01


@pytest.mark.parametrize("fixed", [{"rake": 0.1}, {"trail": 0.2, "wheel_mass": 30.0}])
def test_fixed_parameters_rebuild_the_gear(gear_fmu, fixed):
    """Structural parameters set before initialisation rebuild the mechanism (meshes included):
    same size, a symmetric equilibrium, constraints satisfied."""
    g = Gear(gear_fmu, start=fixed)
    try:
        x = g.equilibrium(g.x0)
        assert g.get("size_independent_states", "size_constraints") == [66, 53]
        assert lateral(g, x) < 1e-9
        assert g.get("out_max_constraint_residual")[0] < 1e-10
        if "trail" not in fixed:
            return
        # the vertical balance does not depend on the trail but for the fore-aft bending it
        # causes (see test_static_stroke_matches_gas_law): twice the trail, twice the margin
        p = dict(g.start)
        assert x[g.index["stroke"]] == pytest.approx(hand_stroke(p, 20e3), abs=6e-5)
    finally:
        g.close()


@pytest.mark.parametrize("Fz", [5000.0, 40000.0])
def test_newton_alone_finds_the_touchdown_equilibrium_of_every_branch_start(gear_fmu, Fz):
    """The study starts its branches by Newton alone (PLANS["NoseGear"].settle: t_max = 0),
    from the start values (the static equilibrium at rest under 20 kN). At the sweep's
    extreme loads and the branches' first speed, that is the equilibrium the touchdown
    simulation settles to (settle tol 1e-3 1/s, then the same Newton): every state within
    1e-9 of its nominal, though the load moves the gear by 0.4-1.7 nominals. Measured: gaps
    4.6e-13 (5 kN, 19 Newton iterations; touchdown 2.2 s simulated) and 1.1e-12 (40 kN, 9;
    2.3 s), the Newton's own precision."""
    from harness.fmi.fmu import FmuModel
    from harness.fmi.system import FmuSystem
    from harness.settle import SettleOptions, settle
    from harness.study import PLANS

    plan = PLANS["NoseGear"]
    assert plan.settle.t_max == 0.0
    with FmuModel(gear_fmu, start_values={**plan.values, "Fz": Fz}) as model:
        system = FmuSystem(model, [plan.parameter])
        newton_only = settle(system, [plan.start], plan.settle)
        touchdown = settle(system, [plan.start], SettleOptions(newton_first=False))
        start = system.start_state([plan.start])
        nominals = np.asarray(system.nominals)
    gap, moved = np.abs(newton_only.x - touchdown.x) / nominals, np.abs(touchdown.x - start) / nominals
    print(f"Fz = {Fz:g}: Newton {newton_only.newton_iterations} iterations, touchdown "
          f"{touchdown.t_settle:.3g} s simulated; largest gap {gap.max():.2e}, moved {moved.max():.3g} nominals")
    assert touchdown.settled and touchdown.t_settle > 0.5, touchdown.message
    assert newton_only.success, newton_only.message
    np.testing.assert_array_less(gap, 1e-9)
    assert moved.max() > 0.1  # the load did move the gear: the comparison is not trivial
