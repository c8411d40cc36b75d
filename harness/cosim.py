"""Time-domain runs on an FMU's Co-Simulation interface (fmi2DoStep).

The FMU integrates itself between communication points (fmubif's FMUs with SUNDIALS CVODE:
BDF, Newton on the model's exact Jacobian), so Python makes one fmi2DoStep and one
fmi2GetReal per communication point instead of one FMI call per derivative, and none of
scipy's per-step work; benchmarks/timedomain.py measures the difference.

A run starts from any state: the states' start values are set before initialisation, which
FMI 2.0 allows for variables with initial="exact" or "approx". `start_problem` says why an
FMU cannot be run that way (no Co-Simulation interface, a state the FMU calculates itself);
harness.verify then integrates the Model Exchange interface with harness.timedomain.
"""
from __future__ import annotations

import logging
import math
import shutil
import time
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.model_description import ModelDescription

from .errors import FmiCallError, FmuError, NonFiniteError, UnknownVariableError
from .fmi import archive
from .fmi.fmu import LogSink, logging_callbacks, problem_categories
from .fmi.system import FmuSystem
from .timedomain import ClassifyOptions, ClassifyResult, default_perturbation, judge, read_output

Array = np.ndarray


def start_problem(md: ModelDescription) -> Optional[str]:
    """Why a Co-Simulation run of this FMU cannot start from a chosen state; None if it can."""
    if md.coSimulation is None:
        return "it has no Co-Simulation interface"
    for unknown in md.derivatives:
        state = unknown.variable.derivative
        if state.initial not in ("exact", "approx"):
            return (f"its state {state.name!r} has initial={state.initial!r}: the FMU calculates "
                    "it, so a run cannot start from a chosen state")
    return None


class CoSimulation:
    """One Co-Simulation instance started from `start` (name -> value, set before
    initialisation: parameters, inputs, states) and stepped on the grid k * dt, recording the
    variables `record` after every step. `advance(t_end)` continues the same run; `t` (m,)
    and `y` (len(record), m) hold what was recorded, the start included.

    tolerance: the relative tolerance handed to fmi2SetupExperiment (fmubif's FMUs use it
        times each state's nominal as the absolute tolerance)."""

    def __init__(self, path: Path | str, start: Mapping[str, float], record: Sequence[str],
                 dt: float, tolerance: float, instance_name: Optional[str] = None) -> None:
        self.path = Path(path)
        md = self.model_description = archive.check_fmu(self.path)
        if md.coSimulation is None:
            raise FmuError(self.path, "it has no Co-Simulation interface (no <CoSimulation> element)")
        if not dt > 0:
            raise ValueError(f"the communication step must be positive, got {dt}")
        variables = {v.name: v for v in md.modelVariables}
        for name in (*start, *record):
            if name not in variables:
                raise UnknownVariableError(self.path, name, list(variables))
        identifier = md.coSimulation.modelIdentifier
        self.dt, self.steps = float(dt), 0
        self._log = LogSink(logging.getLogger(f"harness.fmu.{identifier}"))
        self._folder = None if self.path.is_dir() else archive.extract(self.path)
        self._slave: Optional[FMU2Slave] = None
        try:
            try:  # fmpy raises bare exceptions when the binary does not load or instantiate
                self._slave = FMU2Slave(guid=md.guid, unzipDirectory=str(self._folder or self.path),
                                        modelIdentifier=identifier, instanceName=instance_name or identifier)
            except Exception as exc:
                raise FmuError(self.path, f"cannot load the binary: {exc}") from exc
            self._callbacks = logging_callbacks(self._log)  # the C side keeps a pointer
            self._log.current = []
            try:
                self._slave.instantiate(callbacks=self._callbacks, loggingOn=True)
            except Exception as exc:
                raise FmiCallError(self.path, "fmi2Instantiate", 3, self._log.current,
                                   context="returned NULL for Co-Simulation; wrong GUID or a broken binary?") from exc
            wanted = problem_categories(md)
            if wanted:
                self._call("fmi2SetDebugLogging", lambda: self._slave.setDebugLogging(True, wanted))
            self._call("fmi2SetReal", lambda: self._slave.setReal(
                [variables[n].valueReference for n in start], [float(v) for v in start.values()]),
                context="start values, before initialisation")
            self._call("fmi2SetupExperiment", lambda: self._slave.setupExperiment(
                tolerance=tolerance, startTime=0.0))
            self._call("fmi2EnterInitializationMode", self._slave.enterInitializationMode)
            self._call("fmi2ExitInitializationMode", self._slave.exitInitializationMode)
            self._refs = [variables[n].valueReference for n in record]
            self._t, self._y = [0.0], [self._read()]
        except BaseException:
            self.close()
            raise

    def _call(self, function: str, thunk, context: str = ""):
        self._log.current = []
        try:
            return thunk()
        except FMICallException as exc:
            raise FmiCallError(self.path, function, exc.status, self._log.current, context=context) from None

    def _read(self) -> list[float]:
        values = self._call("fmi2GetReal", lambda: self._slave.getReal(self._refs))
        if not all(math.isfinite(v) for v in values):
            raise NonFiniteError(self.path, f"fmi2GetReal returned {values} at t = {self.time:.6g} "
                                 "of the Co-Simulation run")
        return list(values)

    @property
    def time(self) -> float:
        return self.steps * self.dt

    def advance(self, t_end: float) -> None:
        """Step on to the last grid point at or before t_end (to round-off)."""
        target = int(math.floor(t_end / self.dt + 1e-9))
        while self.steps < target:
            t = self.time
            self._call("fmi2DoStep", lambda: self._slave.doStep(currentCommunicationPoint=t,
                                                                 communicationStepSize=self.dt),
                       context=f"from t = {t:.6g}")
            self.steps += 1
            self._t.append(self.time)
            self._y.append(self._read())

    @property
    def t(self) -> Array:
        return np.array(self._t)

    @property
    def y(self) -> Array:
        return np.array(self._y).T

    def close(self) -> None:
        """Terminate and free the instance and remove the extraction folder (idempotent)."""
        slave, self._slave = self._slave, None
        try:
            if slave is not None and slave.component is not None:
                try:
                    slave.terminate()
                except FMICallException:
                    pass  # freed below anyway
                slave.freeInstance()
            elif slave is not None:
                slave.freeLibrary()
        finally:
            if self._folder is not None:
                shutil.rmtree(self._folder, ignore_errors=True)
                self._folder = None

    def __enter__(self) -> "CoSimulation":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def classify_cosim(system: FmuSystem, x_eq: Array, p: Array, values: Mapping[str, float],
                   output: Optional[str] = None, options: ClassifyOptions = ClassifyOptions(),
                   tolerance: float = 1e-8) -> ClassifyResult:
    """As harness.timedomain.classify, with the perturbed run integrated inside the FMU.

    `system` (the Model Exchange side of the same FMU) gives the state names, nominals and
    the output's value at the equilibrium x_eq; `values` are the parameters and inputs the
    run needs besides the states (those that made x_eq an equilibrium, p included)."""
    if system.n != system.model.n_states:
        raise ValueError("classify_cosim needs every state free (no state pinned as a parameter): "
                         "a Co-Simulation run starts from all of them")
    start = time.perf_counter()
    x_eq = np.asarray(x_eq, dtype=float)
    name = output or system.state_names[0]
    x0 = x_eq + default_perturbation(system, x_eq, options.amplitude)
    y_eq = read_output(system, x_eq[:, None], p, name)[0]
    initial = {**values, **dict(zip(system.state_names, map(float, x0)))}
    with CoSimulation(system.model.path, initial, [name], options.t_end / (options.samples - 1),
                      tolerance, instance_name="fmubif-verify") as run:
        run.advance(options.t_end)
        t, y, steps = run.t, run.y[0], run.steps
    message = f"Co-Simulation, {steps} fmi2DoStep calls at rtol {tolerance:g}"
    return judge(name, t, y, y_eq, options, True, message, start, {"do_step": steps})
