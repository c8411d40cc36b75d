"""Time-domain runs: Co-Simulation (CVODE inside the FMU, fmi2DoStep) against Model Exchange
integrated by harness.timedomain.simulate (scipy's BDF in Python, one FMI call per derivative).

NoseGear (the flexible gear, 66 states), 1 s at V = 10 m/s, Fz = 20 kN, from its start values
(the static equilibrium: little to integrate) and from them with the steering kicked by 0.01 rad
(a transient like the ones verify classifies; 1 s because its structural modes, 30-60 Hz and
lightly damped, cost the Python-driven integrator 5-10 s per simulated second); TrailingWheel,
10 s from its start values (psi = 0.05 rad) at V = 3 m/s, a model whose derivative costs
nanoseconds, for contrast. States recorded every 10 ms by both,
both at rtol 1e-6 (the harness's default); the absolute tolerances are 1e-6 * nominal in the
FMU and 1e-8 * nominal in the harness. Only the integration is timed, not loading and
initialising. The final states of the two runs are compared in units of each state's nominal,
and both trajectories (every INTERVAL) with a reference run (Co-Simulation at rtol REFERENCE_RTOL):
a kicked run settles, so its final states alone say little of the accuracy along the way.
At equal rtol the FMU's absolute tolerances are 100 times the harness's, so CS also runs at
MATCHED_RTOL, where they are equal, for a comparison at comparable accuracy.

Both sides' work is counted: ME from the harness's counters (steps of scipy's BDF, derivative
calls including its finite-difference Jacobians), CS from the FMU's log of CVODE's statistics
(steps, right-hand sides of the integration and of its difference-quotient Jacobians, Newton
iterations and failures, error-test failures), read in a second, untimed run with logging on.
The gear's derivative call costs far more than either integrator's own work, so the ratio of
model calls bounds the ratio of times.
"""
from __future__ import annotations

import re
import tempfile
import time
from ctypes import byref
from pathlib import Path

import fmpy
import numpy as np
from fmpy import calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from harness import FmuModel, FmuSystem
from harness.timedomain import simulate

from .models import benchmark_fmu
from .table import Row

INTERVAL, RTOL = 0.01, 1e-6
REFERENCE_RTOL = 1e-10
# The FMU's absolute tolerances are its rtol times the nominals (the FMU convention), the
# harness's 1e-8 times them whatever its rtol: at this rtol CS has ME's absolute tolerances.
MATCHED_RTOL = 1e-8
STATS = re.compile(r"(\d+) CVODE steps, (\d+) right-hand sides, (\d+) Jacobians \((\d+) right-hand sides in them\), "
                   r"(\d+) Newton iterations, (\d+) Newton failures, (\d+) error test failures")
STAT_NAMES = ("steps", "rhs", "jacobians", "jacobian_rhs", "newton", "newton_failures", "error_test_failures")
# (label, FMU, values imposed (inputs or parameters), start-state kick or None, seconds simulated)
CASES = [
    ("NoseGear 1 s, V = 10, Fz = 20 kN, start values", "NoseGear", {"V": 10.0, "Fz": 20000.0}, None, 1.0),
    ("NoseGear 1 s, V = 10, Fz = 20 kN, steering kicked 0.01 rad", "NoseGear", {"V": 10.0, "Fz": 20000.0},
     ("steering_angle", 0.01), 1.0),
    ("TrailingWheel 10 s, V = 3, start values", "TrailingWheel", {"V": 3.0}, None, 10.0),
]


def _logging_callbacks(messages: list[str]) -> fmi2CallbackFunctions:
    """fmpy's callbacks with a logger that keeps the (formatted) messages."""
    from fmpy.logging import addLoggerProxy

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message:
                                              messages.append(message.decode(errors="replace")))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    return callbacks


def co_simulation(unzip: str, states: list[str], start: dict[str, float], t_end: float, rtol: float = RTOL,
                  count: bool = False) -> tuple[float, np.ndarray, dict[str, int]]:
    """Seconds of the fmi2DoStep loop (a step and a read of the states every INTERVAL), the
    states read (n, steps), and with `count` CVODE's statistics from the FMU's log (empty when
    it has none)."""
    md = fmpy.read_model_description(unzip)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="benchmark")
    messages: list[str] = []
    slave.instantiate(callbacks=_logging_callbacks(messages) if count else None, loggingOn=count)
    try:
        slave.setReal([vr[n] for n in start], list(start.values()))
        slave.setupExperiment(tolerance=rtol, startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        refs = [vr[n] for n in states]
        steps = int(round(t_end / INTERVAL))
        xs = []
        t0 = time.perf_counter()
        for i in range(steps):
            slave.doStep(currentCommunicationPoint=i * INTERVAL, communicationStepSize=INTERVAL)
            xs.append(slave.getReal(refs))
        seconds = time.perf_counter() - t0
        slave.terminate()
    finally:
        slave.freeInstance()
    found = [m for m in (STATS.search(m) for m in messages) if m]
    stats = dict(zip(STAT_NAMES, map(int, found[-1].groups()))) if found else {}
    return seconds, np.array(xs).T, stats


def model_exchange(fmu: Path, values: dict[str, float], kick, t_end: float
                   ) -> tuple[float, np.ndarray, list[str], np.ndarray, dict[str, int]]:
    """Seconds of harness.timedomain.simulate on the ME interface, the states every INTERVAL
    after the start (n, steps), names, nominals, and its counts (steps, derivative calls,
    Jacobians, whether they are exact)."""
    with FmuModel(fmu) as model:
        system = FmuSystem(model, parameters=list(values))
        p = np.array(list(values.values()))
        x0 = system.start_state(p)
        if kick:
            x0[system.state_names.index(kick[0])] += kick[1]
        before = system.counters.copy()
        t0 = time.perf_counter()
        result = simulate(system, x0, p, t_end, t_eval=np.arange(0.0, t_end + INTERVAL / 2, INTERVAL))
        seconds = time.perf_counter() - t0
        if not result.success:
            raise RuntimeError(f"ME run failed: {result.message}")
        calls = system.counters.since(before)
        counts = {"steps": result.nsteps, "calls": calls.get("derivatives", 0), "jacobians": calls.get("jac_x", 0),
                  "exact": model.provides_directional_derivative}
        return seconds, result.x[:, 1:], list(system.state_names), np.asarray(system.nominals), counts


def cs_note(stats: dict[str, int]) -> str:
    if not stats:
        return "no CVODE statistics in the FMU's log"
    return (f"{stats['steps']} steps, {stats['rhs'] + stats['jacobian_rhs']} model calls ({stats['rhs']} + "
            f"{stats['jacobian_rhs']} in {stats['jacobians']} Jacobians), {stats['newton']} Newton iterations, "
            f"{stats['newton_failures']} Newton and {stats['error_test_failures']} error-test failures")


def run() -> list[Row]:
    rows = []
    for label, name, values, kick, t_end in CASES:
        fmu = benchmark_fmu(name)
        with tempfile.TemporaryDirectory() as tmp:
            unzip = fmpy.extract(str(fmu), unzipdir=tmp)
            me_seconds, me_x, names, nominals, me_counts = model_exchange(fmu, values, kick, t_end)
            start = dict(values, **({kick[0]: kick[1]} if kick else {}))
            cs_seconds, cs_x, _ = co_simulation(unzip, names, start, t_end)
            _, _, stats = co_simulation(unzip, names, start, t_end, count=True)
            matched_seconds, matched_x, _ = co_simulation(unzip, names, start, t_end, rtol=MATCHED_RTOL)
            _, _, matched_stats = co_simulation(unzip, names, start, t_end, rtol=MATCHED_RTOL, count=True)
            _, reference, _ = co_simulation(unzip, names, start, t_end, rtol=REFERENCE_RTOL)
            ratio = me_seconds / cs_seconds
            print(f"{label}: Co-Simulation {ratio:.1f}x faster than harness.timedomain.simulate")
            scale = nominals[:, None]
            error = {k: float(np.max(np.abs(v - reference) / scale))
                     for k, v in (("me", me_x), ("cs", cs_x), ("matched", matched_x))}
            rows += [
                Row(f"{label}: ME + harness.timedomain.simulate (scipy BDF)", me_seconds, "s",
                    f"{me_counts['steps']} steps, {me_counts['calls']} model calls "
                    f"({me_counts['jacobians']} {'exact' if me_counts['exact'] else 'finite-difference'} Jacobians"
                    f"{', not counted in them' if me_counts['exact'] else ''})"),
                Row(f"{label}: Co-Simulation, CVODE in the FMU", cs_seconds, "s", cs_note(stats)),
                Row(f"{label}: ME / CS time", ratio, "ratio", "target >= 10"),
                Row(f"{label}: final states, CS vs ME", float(np.max(np.abs(cs_x[:, -1] - me_x[:, -1]) / nominals)),
                    "nominals", "max over the states"),
                Row(f"{label}: trajectory, CS vs CS at rtol {REFERENCE_RTOL:g}", error["cs"], "nominals",
                    f"max over the states every {INTERVAL:g} s; ME vs the same: {error['me']:.3g}"),
                Row(f"{label}: Co-Simulation at rtol {MATCHED_RTOL:g} (ME's absolute tolerances)", matched_seconds, "s",
                    f"{cs_note(matched_stats)}; trajectory vs rtol {REFERENCE_RTOL:g}: {error['matched']:.3g} nominals"),
                Row(f"{label}: ME / CS time, CS at rtol {MATCHED_RTOL:g}", me_seconds / matched_seconds, "ratio",
                    "target >= 10"),
            ]
    return rows
