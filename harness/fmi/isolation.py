"""Isolation: an FMU run in a worker process, so that its crash or hang cannot take the analysis down.

`IsolatedFmuSystem` is the System of `FmuSystem` (f, jac_x, jac_p, outputs, start_state, ...)
with the FMU in a child process (`harness.fmi.worker`); each call is one message over a Pipe (a
whole Jacobian too), answered within a time limit. A worker that dies (SIGSEGV, SIGABRT, exit)
becomes `FmuCrashError`, one that does not answer in time is killed and becomes
`FmuTimeoutError`; both name the FMU, the call, the FMI function entered last and the last lines
of its log and output. The parent process is untouched: every result computed so far stays,
and `restart()` (or a new system for the next branch) starts a fresh worker. The worker's log
records and warnings come back with each answer and are emitted again here, as if the FMU ran
in this process. Inside `pool.shared_workers()` a closed system hands its healthy worker back
for the next system of the same FMU (see `harness.fmi.pool`).

`should_isolate` is the default policy: isolate every FMU that fmubif did not build.
`open_system` opens either kind from the same arguments.
"""
from __future__ import annotations

import contextlib
import logging
import select
import shutil
import signal
import subprocess
import sys
import warnings
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Iterator, Mapping, Optional, Sequence

import numpy as np
from fmpy.model_description import ModelDescription

from ..errors import FmuCrashError, FmuError, FmuTimeoutError, FmuWorkerError
from . import archive, pool
from .fmu import Counters, FmuModel
from .pool import OWN_GENERATION_TOOL
from .system import FmuSystem, JacobianOptions
from .worker import OUTPUT_FILE, WorkerSpec, read_current

Array = np.ndarray
_LOG = logging.getLogger("harness.isolation")
# Where the warnings of every worker are registered: Python's default filter shows a warning
# once per place, and a new worker (a restart, the next branch) must not repeat it.
_RELAYED: dict = {}


def should_isolate(model_description: ModelDescription) -> bool:
    """The default: isolate unless the model description says fmubif generated the FMU.

    A policy against accidents, not a security boundary: any tool can write that name."""
    return (model_description.generationTool or "").strip() != OWN_GENERATION_TOOL


@dataclass(frozen=True)
class IsolationOptions:
    """Time limits of an isolated FMU.

    call_timeout: seconds one call may take (a whole Jacobian is one call; a slow FMU with
        many states needs more).
    start_timeout: seconds to start the worker, extract, load, instantiate and initialise.
    log_lines: how many of the last log and output lines a crash report quotes.
    """

    call_timeout: float = 60.0
    start_timeout: float = 120.0
    log_lines: int = 20


class IsolatedModel:
    """What the parent knows of the FMU without loading it: the checked model description and
    the counters of the calls the worker answered (summed over restarts; a call that crashed
    the worker never reported its own)."""

    def __init__(self, path: Path, model_description: ModelDescription) -> None:
        self.path = path
        self.model_description = model_description
        self.guid: str = model_description.guid
        self.model_name: str = model_description.modelName
        self.model_identifier: str = model_description.modelExchange.modelIdentifier
        me = model_description.modelExchange
        self.provides_directional_derivative = bool(me.providesDirectionalDerivative)
        self.needs_completed_integrator_step = not me.completedIntegratorStepNotNeeded
        self.counters = Counters()
        self.initial_states: Array = np.zeros(0)
        self.log: list[str] = []  # the log lines the worker forwarded, most recent last


class IsolatedFmuSystem:
    """An FMU as x' = f(x, p), like `FmuSystem(FmuModel(path, start_values), parameters, kinds,
    jacobian)`, but with the FMU in a worker process. Close it (or use `with`) to stop the worker.

    `model_description`: the result of `archive.check_fmu(path)` if the caller has it already.
    """

    def __init__(
        self,
        path: Path | str,
        parameters: Sequence[str] = (),
        start_values: Optional[Mapping[str, float]] = None,
        kinds: Optional[Mapping[str, str]] = None,
        jacobian: JacobianOptions = JacobianOptions(),
        debug_logging: bool = False,
        options: IsolationOptions = IsolationOptions(),
        model_description: Optional[ModelDescription] = None,
    ) -> None:
        path = Path(path)
        # The archive checks are pure Python: a malformed file fails here, with no worker started.
        self.model = IsolatedModel(path, model_description or archive.check_fmu(path))
        self.counters = self.model.counters
        self.options = options
        self._spec = WorkerSpec(path=path, parameters=tuple(parameters),
                                start_values=dict(start_values or {}), kinds=kinds,
                                jacobian=jacobian, debug_logging=debug_logging,
                                log_level=logging.getLogger("harness").getEffectiveLevel(),
                                checked=archive.check_record(path))
        self._worker: Optional[pool.Worker] = None
        self._process: Any = None
        self._conn: Optional[Connection] = None
        self._folder: Optional[Path] = None
        self._dead: Optional[FmuWorkerError] = None
        self._base = (0,) * len(vars(self.counters))  # calls of earlier workers, field by field
        self._start(pool.take(path))

    # ---- worker life cycle ------------------------------------------------------------

    def _start(self, worker: pool.Worker) -> None:
        self._worker = worker
        self._process, self._conn, self._folder = worker.process, worker.conn, worker.folder
        # one poll object for the worker's life: cheaper per call than Connection.poll
        self._poller = select.poll()
        self._poller.register(self._conn.fileno(), select.POLLIN)
        self._dead = None
        info = self._exchange("open (extract, load, instantiate, initialise)", self._spec,
                              self.options.start_timeout)
        self.n: int = info["n"]
        self.state_names: list[str] = info["state_names"]
        self.parameter_names: list[str] = info["parameter_names"]
        self.nominals: Array = info["nominals"]
        self.state_bounds: tuple[Array, Array] = info["state_bounds"]
        self.p0: Array = info["p0"]
        self.jacobian_method: str = info["jacobian_method"]
        self.jacobian_relative_error: float = info["jacobian_relative_error"]
        self.model.initial_states = info["initial_states"]
        self.pid: int = info["pid"]

    def restart(self) -> None:
        """A fresh worker (after a crash, or to start clean); counters keep adding up."""
        self._stop()
        self._base = tuple(vars(self.counters).values())
        self._start(pool.launch())

    def close(self) -> None:
        """Close the FMU in the worker, then hand the worker back (inside
        `pool.shared_workers()`) or stop it (idempotent)."""
        if self._process is not None and self._dead is None and self._process.poll() is None:
            try:
                self._exchange("close", ("close", ()), self.options.call_timeout)
                if pool.give_back(self.model.path, self._worker):
                    self._detach()
            except FmuWorkerError:
                pass  # died or hung while closing: stopped below like any dead worker
        self._stop()

    def _detach(self) -> None:
        """Forget the worker, which the pool keeps."""
        self._worker = self._process = self._conn = self._folder = None

    def _stop(self) -> None:
        if self._conn is not None:
            self._conn.close()  # a worker still waiting for a request sees the end and exits
            self._conn = None
        if self._process is not None:
            try:
                self._process.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._process = None
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)
            self._folder = None
        self._worker = None

    def __enter__(self) -> "IsolatedFmuSystem":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self._stop()

    # ---- one request ------------------------------------------------------------------

    def _exchange(self, call: str, message: object, timeout: float) -> Any:
        """Send `message` and return the answer (the spec, first, is answered by the opening)."""
        if self._dead is not None:
            raise FmuError(self.model.path, f"the FMU's worker died earlier ({self._dead.call}); "
                           "call restart() or open the FMU again")
        reply, answered = None, True
        try:
            self._conn.send(message)
            # readable also when the worker died (end of file)
            answered = bool(self._poller.poll(timeout * 1000.0))
            if answered:
                reply = self._conn.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError):
            pass  # reply stays None: the worker is gone
        except BaseException:  # Ctrl-C in the middle of a call: the worker's state is unknown
            self._process.kill()
            self._stop()
            raise
        if not answered:
            self._fail(FmuTimeoutError, call, limit=timeout)
        if reply is None:
            self._fail(FmuCrashError, call)
        status, value, counters, messages = reply
        self._update(counters)
        self._relay(messages)
        if status == "error":
            if message is self._spec:  # the worker could not open the FMU and has exited
                self._stop()
            raise value
        return value

    def _update(self, counters: tuple) -> None:
        if counters:
            for name, base, now in zip(list(vars(self.counters)), self._base, counters):
                setattr(self.counters, name, base + now)

    def _relay(self, messages: list) -> None:
        """The worker's log records and warnings, emitted here (see `harness.fmi.worker`)."""
        for kind, *message in messages:
            if kind == "log":
                name, level, text = message
                self.model.log.append(text)
                logging.getLogger(name).log(level, "%s", text)
            else:
                module, category, text, filename, lineno = message
                warnings.warn_explicit(self._named(text), _warning_class(module, category),
                                       filename, lineno, registry=_RELAYED)
        del self.model.log[:-200]

    def _named(self, text: str) -> str:
        """A warning naming the FMU, so that the user knows which worker it came from."""
        name = self.model.path.name
        return text if name in text else f"{name}: {text}"

    def _fail(self, kind: type, call: str, limit: float = 0.0) -> None:
        """Stop the worker and raise `kind` with everything known about its end."""
        process = self._process
        if kind is FmuTimeoutError:
            process.kill()
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:  # closed its socket but still running: make sure it is gone
            process.kill()
            process.wait()
        function = read_current(self._folder)
        log = self._tail()
        if kind is FmuTimeoutError:
            error: FmuWorkerError = FmuTimeoutError(self.model.path, limit, call, function, log)
        else:
            code = process.returncode
            name = signal.Signals(-code).name if code is not None and code < 0 else None
            cause = f"killed by {name}" if name else f"exit code {code}"
            error = FmuCrashError(self.model.path, cause, call, function, log, signal=name)
        self._dead = error
        self._stop()
        _LOG.error("%s", error)
        raise error

    def _tail(self) -> list[str]:
        try:
            text = (self._folder / OUTPUT_FILE).read_text(encoding="utf-8", errors="replace")
        except OSError:
            return []
        lines = [line for line in text.splitlines() if line.strip()]
        return lines[-self.options.log_lines:]

    def _call(self, method: str, *args: Any) -> Any:
        return self._exchange(method, (method, args), self.options.call_timeout)

    # ---- the System protocol (as FmuSystem) -------------------------------------------------

    def f(self, x: Array, p: Array) -> Array:
        """dx/dt at (x, p), without advancing time."""
        return self._call("f", np.asarray(x, float), np.asarray(p, float))

    def f_many(self, X: Array, p: Array) -> Array:
        """f at each row of X, (m, n), in one request."""
        return self._call("f_many", np.asarray(X, float), np.asarray(p, float))

    def linearise_many(self, X: Array, p: Array) -> tuple[Array, Array, Array]:
        """f, f_x and f_p at each row of X (FmuSystem.linearise_many), in one request."""
        return tuple(self._call("linearise_many", np.asarray(X, float), np.asarray(p, float)))

    def jac_x(self, x: Array, p: Array) -> Array:
        """df/dx, (n, n), computed in the worker in one request."""
        return self._call("jac_x", np.asarray(x, float), np.asarray(p, float))

    def jac_p(self, x: Array, p: Array) -> Array:
        """df/dp, (n, len(p)), computed in the worker in one request."""
        return self._call("jac_p", np.asarray(x, float), np.asarray(p, float))

    def outputs(self, x: Array, p: Array, names: Sequence[str]) -> Array:
        return self._call("outputs", np.asarray(x, float), np.asarray(p, float), list(names))

    def start_state(self, p: Array) -> Array:
        return self._call("start_state", np.asarray(p, float))

    def step_completed(self, x: Array, p: Array) -> bool:
        if not self.model.needs_completed_integrator_step:
            return False  # answered here: no round trip per integrator step
        return self._call("step_completed", np.asarray(x, float), np.asarray(p, float))

    def current_state(self) -> Array:
        return self._call("current_state")


def _warning_class(module: str, name: str) -> type:
    """The worker's warning category, if this process has loaded its module (importing on a
    worker's word would run code), else UserWarning."""
    found = getattr(sys.modules.get(module), name, None)
    return found if isinstance(found, type) and issubclass(found, Warning) else UserWarning


@contextlib.contextmanager
def open_system(
    path: Path | str,
    parameters: Sequence[str] = (),
    start_values: Optional[Mapping[str, float]] = None,
    isolate: Optional[bool] = None,
    kinds: Optional[Mapping[str, str]] = None,
    jacobian: JacobianOptions = JacobianOptions(),
    options: IsolationOptions = IsolationOptions(),
    debug_logging: bool = False,
) -> Iterator[FmuSystem | IsolatedFmuSystem]:
    """The FMU at `path` as a System, isolated or not (None: `should_isolate`); closed on exit.

    Both kinds have `.model.path`, `.model.guid`, `.model.model_name` and `.counters`."""
    path = Path(path)
    md = archive.check_fmu(path) if isolate is not False else None
    if isolate is None:
        isolate = should_isolate(md)
    if isolate:
        with IsolatedFmuSystem(path, parameters, start_values, kinds, jacobian, debug_logging,
                               options, model_description=md) as system:
            yield system
    else:
        with FmuModel(path, start_values=start_values, debug_logging=debug_logging) as model:
            yield FmuSystem(model, parameters, kinds, jacobian)
