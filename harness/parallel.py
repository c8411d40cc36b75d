"""Independent tasks (branches of a sweep, runs of a time-domain grid) in this process, in
worker processes, or on a Dask distributed cluster, with one progress bar.

A task is a module-level function of plain, picklable data (paths, numbers, frozen
dataclasses) that opens its own FMU: an FMU instance cannot cross a process boundary, and
every mode then computes exactly the same numbers. Results reach `on_done` as each task
finishes, so the caller can write it at once.
"""
from __future__ import annotations

import signal
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Callable, Optional, Sequence, TypeVar

from .fmi.pool import share_in_this_process
from .interrupt import check_terminated
from .progress import progress_bar

T = TypeVar("T")
R = TypeVar("R")


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be used: dask.distributed missing, or no scheduler there."""


@dataclass(frozen=True)
class Parallel:
    """Where tasks run: `jobs` worker processes (1: in this process), or the Dask scheduler
    at `scheduler` ("tcp://host:8786"), which then decides the number of workers."""

    jobs: int = 1
    scheduler: Optional[str] = None

    def __post_init__(self) -> None:
        if self.jobs < 1:
            raise ValueError(f"jobs must be at least 1, got {self.jobs}")


def run_tasks(task: Callable[[T], R], items: Sequence[T], on_done: Callable[[int, R], None],
              parallel: Parallel = Parallel(), progress: bool = False, description: str = "tasks") -> None:
    """Call task(item) for every item; on_done(index, result) in this process as each ends.

    An exception in a task propagates (after the tasks still queued are cancelled); tasks
    that report failure as data should return it instead of raising.
    """
    bar = progress_bar(progress, total=len(items), desc=description, unit="task")
    with bar:
        def done(index: int, result: R) -> None:
            on_done(index, result)
            bar.update(1)
            check_terminated()

        if not items:
            return
        if parallel.scheduler is not None:
            _on_dask(task, items, done, parallel.scheduler)
        elif parallel.jobs == 1 or len(items) == 1:
            for i, item in enumerate(items):
                done(i, task(item))
        else:
            _on_processes(task, items, done, min(parallel.jobs, len(items)))


def _quiet_worker() -> None:
    # The parent handles Ctrl-C and SIGTERM (and stops the workers); a worker that also
    # reacted would print its own traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    share_in_this_process()  # the branches this process runs share one worker per FMU


def _on_processes(task: Callable[[T], R], items: Sequence[T], done: Callable[[int, R], None],
                  jobs: int) -> None:
    executor = ProcessPoolExecutor(max_workers=jobs, initializer=_quiet_worker)
    try:
        pending = {executor.submit(task, item): i for i, item in enumerate(items)}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=pending.get):
                done(pending.pop(future), future.result())
    except BaseException:
        # No public call stops a running task (Python < 3.14); an interrupted sweep must
        # not wait for branches it will discard, so the workers are killed (before
        # shutdown, which forgets them).
        for process in list((getattr(executor, "_processes", None) or {}).values()):
            process.kill()
        executor.shutdown(wait=False, cancel_futures=True)
        raise
    executor.shutdown(wait=True)


def _on_dask(task: Callable[[T], R], items: Sequence[T], done: Callable[[int, R], None],
             address: str) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SchedulerError("a Dask scheduler needs dask.distributed: pip install distributed") from None
    try:
        client = Client(address, timeout=30)
    except OSError as exc:
        raise SchedulerError(f"no Dask scheduler at {address}: {exc}") from None
    with client:
        futures = [client.submit(task, item, pure=False) for item in items]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for future in as_completed(futures):
                done(index[future.key], future.result())
        except BaseException:
            client.cancel(futures)
            raise
