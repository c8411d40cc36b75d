"""The child side of FMU isolation: one FMU, opened as FmuModel + FmuSystem, served over a Pipe.

The parent (`harness.fmi.isolation`) sends `(method, args)` for the System calls (`f`, `jac_x`,
...); the worker answers `("ok", result, counters, messages)` or `("error", exception, counters,
messages)`; `messages` are the log records and warnings of the call, in order, for the parent
to emit again as its own: `("log", logger name, level, text)` and `("warning", category
module, category name, text, filename, lineno)`. A native crash or a hang inside the FMU kills
only this process; what the parent needs to explain it is kept outside the process: the name
of the FMI function entered last (in a memory-mapped file) and every log record, warning and
byte of output (in a file, flushed as written).

Started by the parent as `python -c "import harness.fmi.worker as w; w.main()" FD FOLDER` (a
new interpreter rather than a multiprocessing child, so that the user's main script is never
imported again and no guard is needed in it); FD is its end of a socket pair. It imports numpy,
fmpy and the harness' FMI modules before it waits for the first spec, so a worker started early
(`harness.fmi.pool`) is ready when the parent needs it. After "close" it waits for the next spec:
one worker serves one FMU after another, each opened afresh; at the end of its socket it exits.
"""
from __future__ import annotations

import logging
import mmap
import os
import pickle
import shutil
import signal
import socket
import sys
import tempfile
import warnings
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Mapping, Optional, Sequence

from ..errors import FmuError, FmuValidationWarning
from . import archive
from .fmu import FmuModel
from .pool import OUTPUT_FILE
from .system import FmuSystem, JacobianOptions

CURRENT_FILE = "current"  # the FMI function in progress, NUL-padded
CURRENT_SIZE = 128
# A chatty FMU must not fill the disk over a long run: past this size the output file starts
# again (a crash report needs only its last lines).
MAX_OUTPUT_BYTES = 16 * 2**20
# What the worker may be asked: the System protocol of FmuSystem, nothing else.
METHODS = frozenset({"f", "f_many", "linearise_many", "jac_x", "jac_p", "outputs", "start_state",
                     "step_completed", "current_state"})


@dataclass(frozen=True)
class WorkerSpec:
    """Everything the worker needs to open the FMU as the parent asked."""

    path: Path
    parameters: Sequence[str] = ()
    start_values: Mapping[str, float] = field(default_factory=dict)
    kinds: Optional[Mapping[str, str]] = None
    jacobian: JacobianOptions = JacobianOptions()
    debug_logging: bool = False
    log_level: int = logging.WARNING  # records below it are not sent to the parent
    # (records down to INFO still go to the output file, for crash reports)
    checked: Optional[archive.CheckRecord] = None  # the parent's check of the file, adopted


class _Forward(logging.Handler):
    """Keeps the log records (those at `forward_level` or above) and the warnings of the call
    in progress for the reply, and writes each to the output file at once, so that the last
    lines before a crash are on disk."""

    def __init__(self, output, forward_level: int) -> None:
        super().__init__(logging.DEBUG)
        self.output = output
        self.forward_level = forward_level
        self.pending: list[tuple] = []
        self.count = 0

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if record.levelno >= self.forward_level:
            self.pending.append(("log", record.name, record.levelno, message))
        self._write(f"{record.levelname} {record.name}: {message}")

    def warning(self, message, category, filename, lineno, file=None, line=None) -> None:
        """In place of warnings.showwarning."""
        # the class by name: the parent may lack the module of a class defined here
        self.pending.append(("warning", category.__module__, category.__qualname__, str(message),
                             filename, lineno))
        self._write(f"WARNING {category.__name__}: {message}")

    def _write(self, line: str) -> None:
        self.count += 1
        if self.count % 1000 == 0 and os.fstat(self.output.fileno()).st_size > MAX_OUTPUT_BYTES:
            self.output.truncate(0)
            self.output.write("[earlier output dropped]\n")
        self.output.write(f"{line}\n")
        self.output.flush()

    def take(self) -> list[tuple]:
        messages, self.pending = self.pending, []
        return messages


class _Current:
    """The name of the FMI function in progress, in a shared file mapping: it survives a
    SIGKILL of this process, and writing it costs no system call."""

    def __init__(self, folder: Path) -> None:
        with open(folder / CURRENT_FILE, "wb+") as file:
            file.truncate(CURRENT_SIZE)
            self._map = mmap.mmap(file.fileno(), CURRENT_SIZE)

    def __call__(self, function: str) -> None:
        self._map[:] = function.encode("utf-8", "replace")[:CURRENT_SIZE].ljust(CURRENT_SIZE, b"\0")


def read_current(folder: Path) -> str:
    """The FMI function the worker had entered last (for the parent, after the worker died)."""
    try:
        return (folder / CURRENT_FILE).read_bytes().rstrip(b"\0").decode("utf-8", "replace")
    except OSError:
        return ""


def _picklable(exc: BaseException, path: Path) -> BaseException:
    try:
        pickle.dumps(exc)
        return exc
    except Exception:  # an exception holding ctypes objects or the like
        return FmuError(path, f"{type(exc).__name__} in the isolation worker: {exc}")


def main() -> None:
    fd, folder = int(sys.argv[1]), sys.argv[2]
    sock = socket.socket(fileno=fd)
    serve(Connection(sock.detach()), Path(folder))
    sys.stdout.flush()
    sys.stderr.flush()
    # A clean end: the folder is not needed for a crash report (the parent removes it too; a
    # parent that ended without stopping this worker, a process pool's child, does not).
    shutil.rmtree(folder, ignore_errors=True)
    os._exit(0)  # the FMU is closed: skip the interpreter's teardown, which the parent waits for


def _forward_warnings(handler: _Forward) -> None:
    # Every warning goes to the parent, whose filters decide what the user sees and how often,
    # except the model description's: the parent checked the file and warned before starting us.
    warnings.simplefilter("always")
    warnings.filterwarnings("ignore", category=FmuValidationWarning)
    warnings.showwarning = handler.warning


def serve(conn: Connection, folder: Path) -> None:
    """The worker's main loop: a WorkerSpec, then System calls until "close", then the next
    spec; returns when the parent closes its end (or an FMU could not be opened).

    `folder` belongs to the parent, which removes it: the FMU is extracted there too, so that
    nothing is left behind when this process is killed. Its stdout and stderr already go to
    the output file there (the parent opened them so).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the parent to handle
    tempfile.tempdir = str(folder)
    output = open(folder / OUTPUT_FILE, "a", encoding="utf-8", errors="replace")
    handler = _Forward(output, logging.WARNING)
    root = logging.getLogger("harness")
    root.addHandler(handler)
    root.propagate = False
    _forward_warnings(handler)
    enter = _Current(folder)
    opened = 0
    while True:
        try:
            spec: WorkerSpec = conn.recv()
        except EOFError:  # the parent is gone
            return
        if spec is None:  # the parent is done with this worker
            return
        if opened:  # a crash report quotes the output of this FMU's session only
            output.flush()
            output.truncate(0)
        opened += 1
        handler.forward_level = spec.log_level
        root.setLevel(min(spec.log_level, logging.INFO))
        if not _serve_fmu(conn, spec, handler, enter):
            return


def _serve_fmu(conn: Connection, spec: WorkerSpec, handler: _Forward, enter: _Current) -> bool:
    """Open the FMU of `spec` and answer System calls until "close" (True) or the end of the
    parent's socket (False); False also when the FMU could not be opened (the parent stops
    this worker then)."""
    if spec.checked is not None:
        archive.adopt(spec.checked)
    model = None
    try:
        model = FmuModel(spec.path, start_values=spec.start_values,
                         debug_logging=spec.debug_logging, call_hook=enter)
        system = FmuSystem(model, spec.parameters, spec.kinds, spec.jacobian)
    except Exception as exc:
        if model is not None:
            model.close()
        conn.send(("error", _picklable(exc, spec.path), (), handler.take()))
        return False
    info = {"n": system.n, "state_names": system.state_names,
            "parameter_names": system.parameter_names, "nominals": system.nominals,
            "state_bounds": system.state_bounds,
            "p0": system.p0, "jacobian_method": system.jacobian_method,
            "jacobian_relative_error": system.jacobian_relative_error,
            "initial_states": model.initial_states, "pid": os.getpid()}
    conn.send(("ok", info, tuple(vars(model.counters).values()), handler.take()))
    try:
        while True:
            try:
                method, args = conn.recv()
            except EOFError:  # the parent is gone
                return False
            if method == "close":
                break
            try:
                if method not in METHODS:
                    raise ValueError(f"the isolation worker serves {sorted(METHODS)}, not {method!r}")
                reply = ("ok", getattr(system, method)(*args))
            except Exception as exc:
                reply = ("error", _picklable(exc, spec.path))
            conn.send((*reply, tuple(vars(model.counters).values()), handler.take()))
    finally:
        enter("closing the FMU (fmi2Terminate, fmi2FreeInstance)")
        model.close()
    conn.send(("closed", None, tuple(vars(model.counters).values()), handler.take()))
    return True
