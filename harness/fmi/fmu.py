"""`FmuModel`: one FMI 2.0 Model Exchange instance, kept alive for thousands of calls.

A thin, typed layer over fmpy's `FMU2Model` that follows the standard's mode rules:

- Instantiated (before initialisation): every non-constant variable with a start value
  (parameters, inputs) may be set; this is where construction-time `start_values` go.
- Continuous-Time Mode (where the model lives between calls): continuous states
  (`fmi2SetContinuousStates`) and inputs may be set; derivatives, outputs and directional
  derivatives may be read.
- Event Mode: tunable parameters and inputs may be set; `set_tunable` enters it, sets,
  iterates `fmi2NewDiscreteStates` and returns to Continuous-Time Mode.
- Fixed parameters can change only before initialisation ends: `set_fixed` calls
  `fmi2Reset`, initialises again with every value set so far, and restores the states.

The model is treated as autonomous: its time stays at the start time of the model
description's default experiment, since equilibria only exist for autonomous systems.

After an FMI call returns fmi2Error the standard allows only reset (or restoring an FMU
state); the instance then recovers by itself before the next call, by resetting and
initialising again with the values that were accepted and the last good states.
"""
from __future__ import annotations

import contextlib
import enum
import itertools
import logging
import shutil
import types
import weakref
from collections import deque
from ctypes import POINTER, byref, c_double, c_void_p, cast
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Callable, Iterator, Mapping, Optional, Sequence

import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Model, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy
from fmpy.model_description import ModelDescription, ModelVariable

from ..errors import FmiCallError, FmuError, NotSettableError, UnknownVariableError, with_article
from . import archive

Array = np.ndarray
_PDOUBLE = POINTER(c_double)

# FMI 2.0 status codes and the logging level their messages go out at.
_LEVELS = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR,
           4: logging.CRITICAL, 5: logging.DEBUG}
_FMI2_ERROR, _FMI2_FATAL = 3, 4
# Categories worth having on without --verbose: the standard's status categories that report
# problems. Everything else (OpenModelica's logFmi2Call logs every call) is debug output.
_PROBLEM_WORDS = ("error", "fatal", "warning", "discard")


class Mode(enum.Enum):
    INSTANTIATED = "Instantiated"
    EVENT = "Event Mode"
    CONTINUOUS = "Continuous-Time Mode"
    FAILED = "failed (after fmi2Error)"
    FATAL = "unusable (after fmi2Fatal)"
    CLOSED = "closed"


@dataclass
class Counters:
    """Calls made through one model; `FmuSystem` shares the object and counts f and Jacobians."""

    f: int = 0
    jac_x: int = 0
    jac_p: int = 0
    derivatives: int = 0  # fmi2GetDerivatives
    directional: int = 0  # fmi2GetDirectionalDerivative
    outputs: int = 0  # fmi2GetReal
    event_mode: int = 0  # Event Mode round trips for tunable parameters
    resets: int = 0  # fmi2Reset + initialisation (fixed parameters, recovery)

    def as_dict(self) -> dict[str, int]:
        return asdict(self)

    def since(self, earlier: "Counters") -> dict[str, int]:
        """Counts accumulated since the snapshot `earlier` (a `copy()` of this object)."""
        return {f.name: getattr(self, f.name) - getattr(earlier, f.name) for f in fields(self)}

    def copy(self) -> "Counters":
        return Counters(**asdict(self))


class LogSink:
    """Receives the FMU's log: forwards to `logging`, keeps the recent messages for errors.

    A logged line names the FMU's file and the FMI call it came from (the FMU's message rarely
    does); the kept ones need not, since the error that quotes them names both.
    Kept apart from FmuModel so that the C callback holds no reference to the model.
    """

    def __init__(self, logger: logging.Logger, fmu: str = "") -> None:
        self.logger = logger
        self.fmu = fmu  # the FMU's file name
        self.function = ""  # the FMI function in progress
        self.recent: deque[str] = deque(maxlen=200)
        self.current: list[str] = []  # messages logged during the FMI call in progress

    def begin(self, function: str) -> None:
        """An FMI call starts: its messages are collected afresh and logged naming it."""
        self.function = function
        self.current = []

    def __call__(self, component, instance_name, status, category, message) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        line = f"[{cat}] {text}" if cat else text
        self.recent.append(line)
        self.current.append(line)
        self.logger.log(_LEVELS.get(status, logging.ERROR), "%s%s", line, self._origin())

    def _origin(self) -> str:
        where = ", ".join(filter(None, (self.fmu, self.function and f"in {self.function}")))
        return f" ({where})" if where else ""


# fmpy's native logger proxy (which formats the variadic message) forwards to ONE global
# Python callback: the last one registered, for every FMU in the process. So every instance
# registers the same callback, alive as long as this module, which finds the instance's sink
# by the componentEnvironment key; a per-instance callback would dangle once its model is
# freed and crash the next FMU that logs.
_SINKS: "weakref.WeakValueDictionary[int, LogSink]" = weakref.WeakValueDictionary()
_SINK_KEYS = itertools.count(1)
_UNROUTED = logging.getLogger("harness.fmu")


def _dispatch_log(component, instance_name, status, category, message) -> None:
    sink = _SINKS.get(component or 0)
    if sink is not None:
        sink(component, instance_name, status, category, message)
    else:  # an instance not opened through FmuModel (e.g. fmpy's own default callbacks)
        name = instance_name.decode("utf-8", "replace") if instance_name else "?"
        text = message.decode("utf-8", "replace") if message else ""
        _UNROUTED.log(_LEVELS.get(status, logging.ERROR), "%s: %s", name, text)


_DISPATCH_LOG = fmi2CallbackLoggerTYPE(_dispatch_log)


def problem_categories(md: ModelDescription) -> list[str]:
    """The FMU's log categories that report problems (logged without --verbose)."""
    return [c.name for c in md.logCategories if any(w in c.name.lower() for w in _PROBLEM_WORDS)]


def logging_callbacks(sink: LogSink) -> fmi2CallbackFunctions:
    """Callbacks for fmi2Instantiate that route the instance's log to `sink`; keep the
    returned object alive as long as the instance (the FMU keeps a pointer to it)."""
    key = next(_SINK_KEYS)
    _SINKS[key] = sink
    cb = fmi2CallbackFunctions()
    cb.logger = _DISPATCH_LOG
    cb.componentEnvironment = key
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))  # fmpy's native proxy formats the variadic message
    return cb


def _release(handle: list, folder: Optional[Path], mode_box: list, sink: LogSink) -> None:
    """Terminate and free the instance, unload the library, remove the extraction folder."""
    fmu: Optional[FMU2Model] = handle[0]
    try:
        if fmu is not None and fmu.component is not None:
            if mode_box[0] in (Mode.EVENT, Mode.CONTINUOUS):
                sink.begin("fmi2Terminate")
                with contextlib.suppress(Exception):  # best effort: we free it anyway
                    fmu.terminate()
            sink.begin("fmi2FreeInstance")
            fmu.freeInstance()  # also unloads the library
        elif fmu is not None:
            fmu.freeLibrary()  # loaded, never instantiated
    finally:
        mode_box[0] = Mode.CLOSED
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)


class FmuModel:
    """An FMI 2.0 Model Exchange FMU, checked, extracted, instantiated and initialised.

    Parameters
    ----------
    path : an .fmu file or an extracted folder.
    start_values : values set before initialisation: parameters and inputs (the cheap way to
        change fixed parameters) and start values of states with initial='exact'/'approx'.
    debug_logging : switch on every log category of the FMU (else only the problem ones).
    instance_name : the FMU instance name (default: the model identifier).
    call_hook : called with the name of each FMI function just before the call into the
        binary (the isolation worker records it, so that a crash names the function that
        never returned).
    """

    def __init__(
        self,
        path: Path | str,
        start_values: Optional[Mapping[str, float]] = None,
        debug_logging: bool = False,
        instance_name: Optional[str] = None,
        call_hook: Optional[Callable[[str], None]] = None,
    ) -> None:
        self.path = Path(path)
        self._hook = call_hook
        self.model_description: ModelDescription = archive.check_fmu(self.path)
        md = self.model_description
        self.model_identifier: str = md.modelExchange.modelIdentifier
        self.guid: str = md.guid
        self.model_name: str = md.modelName
        self.variables: dict[str, ModelVariable] = {v.name: v for v in md.modelVariables}
        self._states = [u.variable.derivative for u in md.derivatives]
        self.state_names: list[str] = [v.name for v in self._states]
        self.derivative_names: list[str] = [u.variable.name for u in md.derivatives]
        self.n_states = len(self._states)
        self.state_vrs = [v.valueReference for v in self._states]
        self.derivative_vrs = [u.variable.valueReference for u in md.derivatives]
        self.nominals = np.array([_nominal(v) for v in self._states])
        self.start_time = float(md.defaultExperiment.startTime or 0.0) if md.defaultExperiment else 0.0
        me = md.modelExchange
        self.provides_directional_derivative = bool(me.providesDirectionalDerivative)
        self.can_get_and_set_fmu_state = bool(me.canGetAndSetFMUstate)
        self.needs_completed_integrator_step = not me.completedIntegratorStepNotNeeded
        self.counters = Counters()

        # Values accepted so far, by name, re-applied after every reset.
        self._values: dict[str, float] = {}
        self._good_states: Optional[Array] = None
        self.initial_states = np.zeros(self.n_states)
        # Buffers handed to C, with their pointers made once (ctypes casts cost per call).
        self._xbuf, self._dxbuf = np.zeros(self.n_states), np.zeros(self.n_states)
        self._px, self._pdx = self._xbuf.ctypes.data_as(_PDOUBLE), self._dxbuf.ctypes.data_as(_PDOUBLE)
        self._mode_box = [Mode.CLOSED]
        self._log = LogSink(logging.getLogger(f"harness.fmu.{self.model_identifier}"), self.path.name)

        folder = None if self.path.is_dir() else archive.extract(self.path)
        self.unzip_directory: Path = self.path if folder is None else folder
        self._handle: list[Optional[FMU2Model]] = [None]
        self._finalizer = weakref.finalize(self, _release, self._handle, folder, self._mode_box,
                                           self._log)
        try:
            self._fmu = self._handle[0] = self._load(instance_name or self.model_identifier)
            self._instantiate(debug_logging)
            for name, value in (start_values or {}).items():
                if self.kind(name) == "state" and self.variables[name].initial not in ("exact", "approx"):
                    raise NotSettableError(self.path, "a state whose initial value the FMU calculates "
                                           "(initial='calculated'); pin it instead", variable=name)
                self._values[name] = float(value)
            self._initialize(states=None)
        except BaseException:
            self.close()  # a failed construction leaves no instance and no folder behind
            raise

    # ---- life cycle ------------------------------------------------------------------

    def _load(self, instance_name: str) -> FMU2Model:
        self._enter("loading the binary")
        try:
            return FMU2Model(guid=self.guid, unzipDirectory=str(self.unzip_directory),
                             modelIdentifier=self.model_identifier, instanceName=instance_name)
        except Exception as exc:  # fmpy raises bare Exception / AttributeError on load
            raise FmuError(self.path, f"cannot load the binary: {exc}") from exc

    def _instantiate(self, debug_logging: bool) -> None:
        cb = self._callbacks = logging_callbacks(self._log)  # the C side keeps a pointer
        self._enter("fmi2Instantiate")
        try:
            self._fmu.instantiate(callbacks=cb, loggingOn=True)
        except Exception as exc:
            raise FmiCallError(self.path, "fmi2Instantiate", _FMI2_ERROR, self._log.current,
                               context="returned NULL; wrong GUID or a broken binary?") from exc
        self._mode_box[0] = Mode.INSTANTIATED
        wanted = problem_categories(self.model_description)
        if not debug_logging and wanted:
            self._call("fmi2SetDebugLogging", lambda: self._fmu.setDebugLogging(True, wanted))

    def _initialize(self, states: Optional[Array]) -> None:
        """Instantiated -> initialised -> Continuous-Time Mode, optionally restoring states."""
        fmu = self._fmu
        self._call("fmi2SetupExperiment", lambda: fmu.setupExperiment(startTime=self.start_time))
        if self._values:
            vrs, values = self.value_references(list(self._values)), list(self._values.values())
            self._call("fmi2SetReal", lambda: fmu.setReal(vrs, values), context="before initialisation")
        self._call("fmi2EnterInitializationMode", fmu.enterInitializationMode)
        self._call("fmi2ExitInitializationMode", fmu.exitInitializationMode)
        self._mode_box[0] = Mode.EVENT
        self._event_iteration()
        self.initial_states = self.get_states()
        if states is not None:
            self.set_states(states)
        self._good_states = self.get_states()

    def _event_iteration(self) -> None:
        """In Event Mode: fmi2NewDiscreteStates until settled, then Continuous-Time Mode."""
        for _ in range(1000):
            info = self._call("fmi2NewDiscreteStates", self._fmu.newDiscreteStates)
            if info[1]:
                raise FmuError(self.path, "the FMU asked to terminate the simulation during event iteration")
            if not info[0]:
                break
        else:
            raise FmuError(self.path, "event iteration did not converge in 1000 fmi2NewDiscreteStates calls")
        self._call("fmi2EnterContinuousTimeMode", self._fmu.enterContinuousTimeMode)
        self._mode_box[0] = Mode.CONTINUOUS

    def _reinitialize(self, states: Optional[Array]) -> None:
        self.counters.resets += 1
        self._call("fmi2Reset", self._fmu.reset, recover=False)
        self._mode_box[0] = Mode.INSTANTIATED
        self._initialize(states)

    def close(self) -> None:
        """Terminate and free the instance and remove the extraction folder (idempotent)."""
        self._finalizer()

    def __enter__(self) -> "FmuModel":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    @property
    def mode(self) -> Mode:
        return self._mode_box[0]

    @property
    def values(self) -> Mapping[str, float]:
        """The values set so far and accepted by the FMU, by name (read-only view)."""
        return types.MappingProxyType(self._values)

    @property
    def component(self) -> Optional[int]:
        """The instance's fmi2Component as an address, for compiled loops (harness.fmi.fastcall)."""
        return self._fmu.component

    def fmi_function(self, name: str) -> int:
        """The address of the binary's FMI function `name` (the one fmpy calls), for compiled loops."""
        return cast(getattr(self._fmu.dll, name), c_void_p).value

    @property
    def log(self) -> list[str]:
        """The most recent messages of the FMU's log."""
        return list(self._log.recent)

    # ---- calls and their failures ---------------------------------------------------

    def _call(self, function: str, thunk: Callable, variable: Optional[str] = None,
              context: str = "", recover: bool = True):
        """Run one fmpy call; fmi2Error/fmi2Fatal become FmiCallError carrying the FMU's log."""
        if recover and self.mode == Mode.FAILED:
            self._recover()
        if self.mode in (Mode.FATAL, Mode.CLOSED):
            raise FmuError(self.path, f"the FMU instance is {self.mode.value}; open the FMU again")
        self._enter(function)
        try:
            return thunk()
        except FMICallException as exc:
            raise self._failed(function, exc.status, variable, context) from None

    def _failed(self, function: str, status: int, variable: Optional[str] = None,
                context: str = "") -> FmiCallError:
        """The instance after an FMI call returned `status` (fmi2Error or worse), and its error."""
        self._mode_box[0] = Mode.FATAL if status >= _FMI2_FATAL else Mode.FAILED
        return FmiCallError(self.path, function, status, self._log.current, variable=variable,
                            context=context)

    def run_compiled(self, function: str, loop: Callable[[], Optional[tuple[str, int, str]]]) -> None:
        """Run a compiled loop of FMI calls (harness.fmi.fastcall) in Continuous-Time Mode, announced
        once as `function` to the log and the call hook; `loop` returns None, or the FMI function
        that failed, its status and where in the loop, which becomes FmiCallError as a single
        failed call does."""
        self._require(Mode.CONTINUOUS)
        self._enter(function)
        failure = loop()
        if failure is not None:
            raise self._failed(failure[0], failure[1], context=failure[2])

    def _enter(self, function: str) -> None:
        self._log.begin(function)
        if self._hook is not None:
            self._hook(function)

    def _recover(self) -> None:
        """After fmi2Error: reset and initialise again with the accepted values and last good states."""
        self._mode_box[0] = Mode.INSTANTIATED  # fmi2Reset is allowed in any non-fatal state
        self._reinitialize(self._good_states)

    def _require(self, *modes: Mode) -> None:
        if self.mode == Mode.FAILED:
            self._recover()
        if self.mode not in modes:
            raise FmuError(self.path, f"the instance is in {self.mode.value}; this call needs "
                           + " or ".join(m.value for m in modes))

    # ---- variables --------------------------------------------------------------------

    def variable(self, name: str) -> ModelVariable:
        """The model variable `name`; UnknownVariableError with the closest names otherwise."""
        try:
            return self.variables[name]
        except KeyError:
            raise UnknownVariableError(self.path, name, self.variables) from None

    def kind(self, name: str) -> str:
        """How `name` can be set: 'state', 'input', 'tunable' or 'fixed'; NotSettableError else."""
        var = self.variable(name)
        if name in self.state_names:
            return "state"
        if var.type != "Real":
            raise NotSettableError(self.path, f"{with_article(var.type)} variable; only Real variables "
                                   "can be set", variable=name)
        if var.variability == "constant":
            raise NotSettableError(self.path, "a constant (variability='constant') cannot be set",
                                   variable=name)
        if var.causality == "input":
            return "input"
        if var.causality == "parameter" and var.variability in ("tunable", "fixed"):
            return var.variability
        raise NotSettableError(
            self.path, f"causality={var.causality!r}, variability={var.variability!r}: only states, "
            "inputs and parameters can be set", variable=name)

    def value_references(self, names: Sequence[str]) -> list[int]:
        return [self.variable(n).valueReference for n in names]

    def state_dependencies(self) -> list[Optional[list[int]]]:
        """For each derivative, the indices of the states it depends on by the model structure
        (<Derivatives> dependencies; inputs and parameters left out), None where undeclared
        (it may then depend on every state)."""
        index = {(v.type, v.valueReference): i for i, v in enumerate(self._states)}  # aliases too

        def states(unknown) -> Optional[list[int]]:
            if unknown.dependencies is None:
                return None
            keys = {(v.type, v.valueReference) for v in unknown.dependencies}
            return sorted(index[k] for k in keys & index.keys())
        return [states(u) for u in self.model_description.derivatives]

    def nominal(self, name: str) -> float:
        """Nominal value of a variable (1 when the model description gives none)."""
        return _nominal(self.variable(name))

    # ---- states, derivatives, outputs ------------------------------------------------

    def set_states(self, x: Array) -> None:
        self._require(Mode.CONTINUOUS)
        self._xbuf[:] = x
        self._call("fmi2SetContinuousStates",
                   lambda: self._fmu.setContinuousStates(self._px, self.n_states))

    def get_states(self) -> Array:
        self._require(Mode.CONTINUOUS, Mode.EVENT)
        x = np.zeros(self.n_states)
        self._call("fmi2GetContinuousStates",
                   lambda: self._fmu.getContinuousStates(x.ctypes.data_as(_PDOUBLE), self.n_states))
        return x

    def get_derivatives(self) -> Array:
        """dx/dt at the current states, inputs, parameters and time (time does not advance)."""
        self._require(Mode.CONTINUOUS)
        self.counters.derivatives += 1
        self._call("fmi2GetDerivatives", lambda: self._fmu.getDerivatives(self._pdx, self.n_states))
        return self._dxbuf.copy()

    def get_real(self, vrs: Sequence[int]) -> Array:
        self._require(Mode.CONTINUOUS, Mode.EVENT)
        self.counters.outputs += 1
        return np.array(self._call("fmi2GetReal", lambda: self._fmu.getReal(list(vrs))))

    def directional_derivative(self, unknowns: Sequence[int], knowns: Sequence[int], seed: Array) -> Array:
        """d(unknowns)/d(knowns) . seed at the current point (fmi2GetDirectionalDerivative)."""
        if not self.provides_directional_derivative:
            raise FmuError(self.path, "the FMU does not provide directional derivatives")
        self._require(Mode.CONTINUOUS)
        self.counters.directional += 1
        return np.array(self._call(
            "fmi2GetDirectionalDerivative",
            lambda: self._fmu.getDirectionalDerivative(list(unknowns), list(knowns), list(map(float, seed)))))

    def completed_integrator_step(self) -> bool:
        """Tell the FMU that an integrator step was accepted; True if it asks for an event."""
        if not self.needs_completed_integrator_step:
            return False
        self._require(Mode.CONTINUOUS)
        enter_event, terminate = self._call("fmi2CompletedIntegratorStep",
                                            self._fmu.completedIntegratorStep)
        if terminate:
            raise FmuError(self.path, "the FMU asked to terminate the simulation")
        return bool(enter_event)

    def event_update(self) -> None:
        """An event the FMU asked for: Event Mode, iteration, back to Continuous-Time Mode."""
        self._require(Mode.CONTINUOUS)
        self._call("fmi2EnterEventMode", self._fmu.enterEventMode)
        self._mode_box[0] = Mode.EVENT
        self._event_iteration()

    # ---- setting values -------------------------------------------------------------

    def set(self, values: Mapping[str, float]) -> None:
        """Set variables by name, each the way the standard allows for its kind.

        Inputs in Continuous-Time Mode; all tunable parameters in one Event Mode round trip;
        all fixed parameters in one reset and re-initialisation (states kept); states by
        overwriting their entry of the state vector.
        """
        groups: dict[str, dict[str, float]] = {}
        for name, value in values.items():
            groups.setdefault(self.kind(name), {})[name] = float(value)
        if "input" in groups:
            self.set_inputs(list(groups["input"]), list(groups["input"].values()))
        if "tunable" in groups:
            self.set_tunable(list(groups["tunable"]), list(groups["tunable"].values()))
        if "fixed" in groups:
            self.set_fixed(list(groups["fixed"]), list(groups["fixed"].values()))
        if "state" in groups:
            x = self.get_states()
            for name, value in groups["state"].items():
                x[self.state_names.index(name)] = value
            self.set_states(x)

    def set_inputs(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Inputs: allowed in Continuous-Time Mode (and Event Mode)."""
        self._require(Mode.CONTINUOUS, Mode.EVENT)
        self._set_real(names, values, context=f"setting inputs in {self.mode.value}")

    def set_tunable(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Tunable parameters: enter Event Mode, set, iterate, back to Continuous-Time Mode."""
        self._require(Mode.CONTINUOUS)
        self.counters.event_mode += 1
        self._call("fmi2EnterEventMode", self._fmu.enterEventMode)
        self._mode_box[0] = Mode.EVENT
        self._set_real(names, values, context="setting tunable parameters in Event Mode")
        self._event_iteration()

    def set_fixed(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Fixed parameters: fmi2Reset, initialise again with the new values, keep the states."""
        states = self.get_states()
        self.value_references(names)  # unknown names fail before the reset
        accepted = dict(self._values)
        self._values.update(zip(names, map(float, values)))
        try:
            self._reinitialize(states)
        except FmiCallError:
            self._values = accepted  # a refused value must not poison the recovery
            raise

    def _set_real(self, names: Sequence[str], values: Sequence[float], context: str) -> None:
        vrs = self.value_references(names)
        values = [float(v) for v in values]
        variable = names[0] if len(names) == 1 else ", ".join(names)
        self._call("fmi2SetReal", lambda: self._fmu.setReal(vrs, values), variable=variable,
                   context=context)
        self._values.update(zip(names, values))

    def adopt_value(self, name: str) -> float:
        """Read a variable's current value and count it as set, so that pushing the same value
        again costs nothing (for a fixed parameter it would cost a reset)."""
        value = float(self.get_real([self.variable(name).valueReference])[0])
        self._values.setdefault(name, value)
        return value

    def remember_good_states(self, x: Array) -> None:
        """States to restore if the FMU fails later (the last point where it worked)."""
        self._good_states = np.array(x, dtype=float)

    # ---- FMU state ----------------------------------------------------------------------

    @contextlib.contextmanager
    def preserved(self) -> Iterator[None]:
        """Run a block and put the instance back as it was (fmi2Get/SetFMUstate if supported)."""
        if self.can_get_and_set_fmu_state:
            self._require(Mode.CONTINUOUS)
            state = self._call("fmi2GetFMUstate", self._fmu.getFMUstate)
            values = dict(self._values)
            try:
                yield
            finally:
                self._call("fmi2SetFMUstate", lambda: self._fmu.setFMUstate(state), recover=False)
                self._mode_box[0] = Mode.CONTINUOUS
                self._values = values  # what the restored FMU state holds
                self._good_states = self.get_states()
                self._call("fmi2FreeFMUstate", lambda: self._fmu.freeFMUstate(state))
        else:
            x, values = self.get_states(), dict(self._values)
            try:
                yield
            finally:
                # Values first set inside the block go back to their start values.
                before = {n: float(self.variables[n].start) for n in self._values
                          if n not in values and self.variables[n].start is not None}
                before.update(values)
                changed = {n: v for n, v in before.items() if self._values.get(n) != v}
                if changed:
                    self.set(changed)
                self.set_states(x)


def _nominal(var: ModelVariable) -> float:
    try:
        value = abs(float(var.nominal)) if var.nominal is not None else 1.0
    except ValueError:
        value = 1.0
    return value if value > 0 and np.isfinite(value) else 1.0
