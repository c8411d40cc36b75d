"""The worker processes of isolated FMUs: started early, and reused within a command.

A worker's start is a new interpreter importing numpy, fmpy and the harness' FMI modules
(0.2-0.4 s). Inside `shared_workers()` (every `fmubif` command runs in one) a command pays it
once per FMU: a closed `IsolatedFmuSystem` hands its worker back, idle, and the next system of
the same FMU takes it (a sweep's branches, a verify grid); `prestart(path)` starts one before it
is needed, so that its start overlaps the command's own imports on another core. A worker that
crashed or timed out is never handed back (the system stopped it): the next system starts a
new one. Outside `shared_workers()` each system starts and stops its own worker. The scope
belongs to the process that opened it (a worker serves one parent): a forked child of a process
pool has its own, for its whole life (`share_in_this_process`). `started()` counts the workers
this process launched. This module imports no numpy or fmpy: the command line starts workers
before it imports anything heavy.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import zipfile
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Iterator, Optional
from xml.etree import ElementTree

OUTPUT_FILE = "output.log"  # in a worker's folder: its stdout and stderr, and its log records
OWN_GENERATION_TOOL = "fmubif"  # the generationTool of the FMUs fmubif builds (not isolated)
_MODEL_DESCRIPTION = "modelDescription.xml"  # archive.MODEL_DESCRIPTION, without fmpy's import
# The worker imports only the harness modules it needs: an empty `harness` package, then
# `harness.fmi.worker` (and through it `harness.errors` and the FMI modules) alone.
_WORKER_COMMAND = ("import sys, types; package = types.ModuleType('harness'); "
                   "package.__path__ = [sys.argv[3]]; sys.modules['harness'] = package; "
                   "import harness.fmi.worker as w; w.main()")
_PACKAGE_DIR = str(Path(__file__).resolve().parents[1])
_LOCK = threading.RLock()  # the pool is shared by the threads of a command (prestart launches under it)
_LAUNCHES = [0]  # workers launched by this process (a forked child counts on from its parent's)


@dataclass
class Worker:
    """A worker process, its end of the socket and its folder (output file, FMI function in
    progress, the FMU's extraction)."""

    process: subprocess.Popen
    conn: Connection
    folder: Path


def launch() -> Worker:
    """A new interpreter running the worker, its stdout and stderr into the output file of a
    new folder; it waits for a `WorkerSpec`.

    Not multiprocessing: its spawn and forkserver methods import the user's main script again
    in the child (a script without the __main__ guard would fail), and fork would copy the
    parent's loaded FMUs and threads. A session of its own keeps the terminal's Ctrl-C for the
    parent alone."""
    folder = Path(tempfile.mkdtemp(prefix="fmubif-worker-"))
    ours, theirs = socket.socketpair()
    # this interpreter's module path, so that the worker finds fmpy and numpy where we did
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    try:
        with open(folder / OUTPUT_FILE, "ab") as output:
            process = subprocess.Popen(
                [sys.executable, "-c", _WORKER_COMMAND, str(theirs.fileno()), str(folder),
                 _PACKAGE_DIR],
                stdin=subprocess.DEVNULL, stdout=output, stderr=subprocess.STDOUT, env=env,
                pass_fds=[theirs.fileno()], start_new_session=True)
    except BaseException:
        ours.close()
        shutil.rmtree(folder, ignore_errors=True)
        raise
    finally:
        theirs.close()  # the worker's end must close when the worker dies
    with _LOCK:
        _LAUNCHES[0] += 1
    return Worker(process, Connection(ours.detach()), folder)


def started() -> int:
    """How many workers this process has launched so far."""
    return _LAUNCHES[0]


def stop(worker: Worker) -> None:
    """Let an idle worker go (a None in place of a spec: a forked child holding a copy of the
    socket must not keep it waiting), reap it, remove its folder."""
    with contextlib.suppress(OSError):
        worker.conn.send(None)
    worker.conn.close()
    try:
        worker.process.wait(timeout=2.0)
    except subprocess.TimeoutExpired:
        worker.process.kill()
        worker.process.wait()
    shutil.rmtree(worker.folder, ignore_errors=True)


class _Pool:
    """Idle workers by FMU (resolved path), of the process that opened the scope."""

    def __init__(self) -> None:
        self.pid = os.getpid()
        self.idle: dict[Path, list[Worker]] = {}

    def close(self) -> None:
        for workers in self.idle.values():
            for worker in workers:
                stop(worker)
        self.idle.clear()


_POOL: Optional[_Pool] = None


def _active() -> Optional[_Pool]:
    return _POOL if _POOL is not None and _POOL.pid == os.getpid() else None


@contextlib.contextmanager
def shared_workers() -> Iterator[None]:
    """Within the block, workers are handed back and reused (a nested block uses the outer
    one's); at its end the idle ones are stopped."""
    global _POOL
    with _LOCK:
        outer = _active()
        if outer is None:
            _POOL = _Pool()
    try:
        yield
    finally:
        if outer is None:
            with _LOCK:
                pool, _POOL = _POOL, None
            pool.close()


def share_in_this_process() -> None:
    """Reuse workers for the rest of this process's life (a process pool's child: its idle
    workers see their socket close when it ends, and go, removing their folders)."""
    global _POOL
    with _LOCK:
        if _active() is None:
            _POOL = _Pool()


def isolated_by_default(path: Path | str) -> bool:
    """What `isolation.should_isolate` will say of the FMU at `path`, read cheaply, to start its
    worker early: the generationTool of the model description's root element, parsed up to
    there with the standard library. False if the file cannot be read so (its check says why)."""
    path = Path(path)
    try:
        with contextlib.ExitStack() as stack:
            if path.is_dir():
                source = stack.enter_context(open(path / _MODEL_DESCRIPTION, "rb"))
            else:
                source = stack.enter_context(
                    stack.enter_context(zipfile.ZipFile(path)).open(_MODEL_DESCRIPTION))
            _, root = next(ElementTree.iterparse(source, events=("start",)))
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError, StopIteration):
        return False
    return (root.get("generationTool") or "").strip() != OWN_GENERATION_TOOL


def prestart(path: Path | str) -> bool:
    """Start an idle worker for the FMU at `path` now, unless one is idle already; False
    outside `shared_workers()` (nothing would take it)."""
    key = Path(path).resolve()
    with _LOCK:
        pool = _active()
        if pool is None or pool.idle.get(key):
            return False
        pool.idle.setdefault(key, []).append(launch())
    return True


def take(path: Path | str) -> Worker:
    """An idle worker of the FMU at `path` if there is a live one, else a new one."""
    key = Path(path).resolve()
    with _LOCK:
        pool = _active()
        idle = pool.idle.get(key, []) if pool is not None else []
        while idle:
            worker = idle.pop()
            if worker.process.poll() is None:
                return worker
            stop(worker)  # died while idle (killed from outside): reaped, folder removed
    return launch()


def give_back(path: Path | str, worker: Worker) -> bool:
    """Keep `worker` (its FMU closed, waiting for a spec) for the next system of the FMU at
    `path`; False, and nothing kept, outside `shared_workers()`."""
    with _LOCK:
        pool = _active()
        if pool is None:
            return False
        pool.idle.setdefault(Path(path).resolve(), []).append(worker)
    return True
