"""Figures drawn by a process of their own, started when a command starts: matplotlib's
import (0.4-0.7 s) then runs beside the computation, on the other core, instead of after it.

`figure_process()` starts `python -c "... serve()"`, which imports matplotlib and
`harness.plots` at once and then waits for one request on its stdin: the figures to draw, each
from a result document already written (as `fmubif plot` draws them, so the figure is the one
the command would have drawn itself), and the formats. `FigureProcess.draw` sends it and waits
for the answer: the files written, or `FigureError` saying what went wrong (a crash of the
process too); the result documents stay as written. A command that ends before drawing lets
the process go (it is killed at the end of the block). `prestart()` starts it before the
command line imports its commands (`harness.cli.program`); this module imports nothing heavy.
"""
from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterator, Sequence

from .errors import ResultExistsError

_COMMAND = "from harness.figure_process import serve; serve()"
# Drawing the figures of one command takes a second or two; a process silent for this long is stuck.
DRAW_TIMEOUT = 600.0
KINDS = ("branch", "sweep", "boundary")


class FigureError(RuntimeError):
    """A figure could not be drawn; the result documents it was drawn from are written."""


@dataclass(frozen=True)
class Figure:
    """One figure: `kind` (branch, sweep, boundary) drawn from the JSON document at
    `document` into `target` (its suffix replaced by each format's)."""

    kind: str
    document: str
    target: str
    overwrite: bool = False


class FigureProcess:
    """The plotting process of a command (see the module's docstring)."""

    def __init__(self) -> None:
        # this interpreter's module path, so that the child imports this harness
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        self.process = subprocess.Popen(
            [sys.executable, "-c", _COMMAND], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, env=env, start_new_session=True)  # Ctrl-C is the parent's

    def draw(self, figures: Sequence[Figure]) -> list[Path]:
        """Draw `figures` in the formats of `results.figure_formats`; the files written."""
        from . import results

        request = {"formats": list(results.figure_formats), "figures": [asdict(f) for f in figures]}
        names = ", ".join(Path(f.target).name for f in figures)
        try:
            out, err = self.process.communicate(json.dumps(request).encode(), timeout=DRAW_TIMEOUT)
        except subprocess.TimeoutExpired:
            self.close()
            raise FigureError(f"{names}: the plotting process did not answer within "
                              f"{DRAW_TIMEOUT:g} s; the result files are written") from None
        reply = _reply(out)
        if reply is None:
            tail = " | ".join(err.decode(errors="replace").strip().splitlines()[-5:])
            raise FigureError(f"{names}: the plotting process ended without drawing (exit code "
                              f"{self.process.returncode}{': ' + tail if tail else ''}); "
                              "the result files are written, `fmubif plot` draws them")
        if "error" in reply:
            if reply.get("exists"):
                raise ResultExistsError(reply["error"])
            raise FigureError(f"{names}: {reply['error']}; the result files are written, "
                              "`fmubif plot` draws them")
        return [Path(p) for p in reply["written"]]

    def close(self) -> None:
        """Stop the process if it is still running (idempotent)."""
        if self.process.poll() is None:
            self.process.kill()
        self.process.communicate()


def _reply(out: bytes) -> dict | None:
    try:
        reply = json.loads(out.decode().strip().splitlines()[-1])
    except (IndexError, ValueError, UnicodeDecodeError):
        return None
    return reply if isinstance(reply, dict) else None


_PRESTARTED: list[FigureProcess] = []  # started by `prestart`, for the next `figure_process()`


class InProcess:
    """The figures drawn here, where matplotlib is imported already (a script or a test run
    that drew before): a process of their own would only import it again."""

    def draw(self, figures: Sequence[Figure]) -> list[Path]:
        from . import results

        if not results.figure_formats:  # --figures none: not even matplotlib is imported
            return []
        return [p for f in figures for p in _draw(f)]

    def close(self) -> None:
        pass


def _matplotlib_loaded() -> bool:
    return "matplotlib.figure" in sys.modules


def prestart() -> None:
    """Start the plotting process now (at the start of a command that draws, before its own
    imports), for the next `figure_process()` block of this process to use."""
    if not _PRESTARTED and not _matplotlib_loaded():
        _PRESTARTED.append(FigureProcess())


def discard_prestarted() -> None:
    """Stop a process `prestart` started that no block used (the command ended without one)."""
    while _PRESTARTED:
        _PRESTARTED.pop().close()


@contextlib.contextmanager
def figure_process() -> Iterator[FigureProcess | InProcess]:
    """A plotting process for the block (the prestarted one, if any), stopped at its end; or,
    with matplotlib imported in this process already or no figure format asked for, this
    process."""
    from . import results

    if _PRESTARTED:
        figures: FigureProcess | InProcess = _PRESTARTED.pop()
    else:
        here = _matplotlib_loaded() or not results.figure_formats
        figures = InProcess() if here else FigureProcess()
    try:
        yield figures
    finally:
        figures.close()


# ---- the child --------------------------------------------------------------------------------

def serve() -> None:
    """The plotting process: import, read one request from stdin, draw, answer on stdout."""
    from . import results

    reply_to = sys.stdout
    sys.stdout = sys.stderr  # whatever a library prints must not garble the answer
    # the imports this process is for, made before the request arrives
    import matplotlib.backends.backend_agg  # noqa: F401  (PNG, the default format)
    import matplotlib.figure  # noqa: F401  (harness.plots imports it when it draws)

    from . import plots  # noqa: F401

    text = sys.stdin.read()
    if not text.strip():
        return  # the command ended without asking
    request = json.loads(text)
    try:
        results.set_figure_formats(request["formats"])
        written = [str(p) for f in request["figures"] for p in _draw(Figure(**f))]
        reply: dict = {"written": written}
    except ResultExistsError as exc:
        reply = {"error": str(exc), "exists": True}
    except Exception as exc:  # any failure of matplotlib or of a document: said, not raised
        reply = {"error": f"{type(exc).__name__}: {exc}"}
    print(json.dumps(reply), file=reply_to, flush=True)


def _draw(figure: Figure) -> list[Path]:
    """The figure as `harness.analysis.write_branch` / `write_sweep` draw it."""
    from continuation import Branch

    from . import plots, results

    doc = json.loads(Path(figure.document).read_text(encoding="utf-8"))
    if figure.kind == "branch":
        drawn = plots.branch_figure(Branch.from_dict(doc), doc["plot_state"], doc["units"])
    elif figure.kind == "sweep":
        drawn = plots.sweep_figure(doc)
    elif figure.kind == "boundary":
        drawn = plots.boundary_figure(doc)
    else:
        raise ValueError(f"unknown figure kind {figure.kind!r}; choose from {', '.join(KINDS)}")
    return results.save_figure(drawn, Path(figure.target), figure.overwrite)
