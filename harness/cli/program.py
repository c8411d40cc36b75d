"""The `fmubif` command line: the parser of every subcommand, logging, and how errors end.

Errors of the harness (bad FMU, unknown variable, FMU failures, no equilibrium, a result in
the way) end the program with exit code 1 and one line on stderr, without a traceback; a
bad argument found while a command runs is a usage error (exit code 2); `--verbose` shows
the FMU's log as it comes.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys
import warnings
from typing import TYPE_CHECKING, Optional, Sequence

from .. import figure_process
from ..errors import FmuError, ResultExistsError
from ..figure_process import FigureError
from ..fmi import pool

if TYPE_CHECKING:
    from .command import Command

log = logging.getLogger("fmubif")
# Commands whose figures `figure_process` draws, and those that may isolate an FMU named on the
# command line: their plotting process and worker start before anything is imported here.
DRAWING = ("continue", "sweep")
ISOLATING = ("settle", "continue", "sweep", "verify")
_GLOBAL_FLAGS = ("-v", "--verbose", "-q", "--quiet")


# The module of each subcommand, in the order `fmubif --help` lists them: a command imports
# its own module only (tests/test_startup.py checks this against the modules' COMMANDS)
COMMAND_MODULES = {"info": "fmu_commands", "settle": "fmu_commands",
                   "continue": "branch_commands", "sweep": "branch_commands",
                   "cycles": "branch_commands", "verify": "verify_command",
                   "plot": "plot_command", "study": "study_command",
                   "compare": "compare_command"}


def commands(only: Optional[str] = None) -> list["Command"]:
    """Every subcommand, or the one named `only` if there is one by that name (imported here,
    not with this module: `main` starts the helper processes of a command first)."""
    names = [only] if only in COMMAND_MODULES else list(COMMAND_MODULES)
    modules = dict.fromkeys(COMMAND_MODULES[name] for name in names)
    found = [command for module in modules
             for command in importlib.import_module(f"{__package__}.{module}").COMMANDS]
    return [command for command in found if command.name in names]


def _subcommand(argv: Sequence[str]) -> Optional[str]:
    """The subcommand named in `argv`, read past the global options only (the parser does it
    properly later); None for help or anything unexpected."""
    if "-h" in argv or "--help" in argv:
        return None
    args = iter(argv)
    for arg in args:
        if arg == "--figures":
            next(args, None)
        elif arg not in _GLOBAL_FLAGS and not arg.startswith("--figures="):
            return None if arg.startswith("-") else arg
    return None


def _no_figures(argv: Sequence[str]) -> bool:
    """Whether `argv` asks for no figures (`--figures none`), read as `_subcommand` reads it."""
    args = iter(argv)
    for arg in args:
        if arg == "--figures":
            return next(args, "").strip().lower() == "none"
        if arg.startswith("--figures="):
            return arg.split("=", 1)[1].strip().lower() == "none"
    return False


def build_parser(only: Optional[str] = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or of the one named `only` alone (when there is one)."""
    parser = argparse.ArgumentParser(
        prog="fmubif", description="Bifurcation analysis of FMI 2.0 Model Exchange FMUs")
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("--verbose", "-v", action="store_true", help="show the FMU's log")
    noise.add_argument("--quiet", "-q", action="store_true", help="no progress bars or summaries")
    parser.add_argument("--figures", default="png", metavar="FORMATS",
                        help="formats of every figure written, comma-separated from png, pdf, svg, "
                             "or none (default png; `fmubif --figures pdf plot FOLDER` adds them "
                             "later)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in commands(only):
        sp = sub.add_parser(command.name, help=command.help, description=command.help)
        command.add_arguments(sp)
        sp.set_defaults(run=command.run)
    return parser


class _DropFmuErrors(logging.Filter):
    """Without --verbose, FMU error messages reach the user inside the exception message."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.name.startswith("harness.fmu") and record.levelno >= logging.ERROR)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    log.warning("%s", message)


# fmubif's loggers (the FMU's log is under harness.fmu): --verbose shows their debug lines,
# and not those of the libraries below (matplotlib, PIL, fsspec, asyncio, distributed, ...).
_OWN_LOGGERS = ("fmubif", "harness", "continuation")


def _configure_logging(verbose: bool) -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    if not verbose:
        handler.addFilter(_DropFmuErrors())
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(logging.WARNING)
    for name in _OWN_LOGGERS:
        logging.getLogger(name).setLevel(logging.DEBUG if verbose else logging.NOTSET)


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    with pool.shared_workers():  # one isolation worker per FMU for the whole command
        _start_helpers(argv)
        try:
            return _run(argv)
        finally:
            figure_process.discard_prestarted()


def _start_helpers(argv: Sequence[str]) -> None:
    """Start the plotting process and the isolation worker the command will want, guessed from
    `argv`, so that their imports (matplotlib's, the worker's numpy and fmpy) run beside this
    process's own on the other core. A wrong guess costs an idle process: the command itself
    decides, after parsing (`arguments.start_worker_early`)."""
    command = _subcommand(argv)
    if command in DRAWING and not _no_figures(argv):
        figure_process.prestart()
    one_process = not {"--no-isolate", "--jobs", "--scheduler"} & set(argv)
    fmus = [a for a in argv if a.endswith(".fmu")]
    if command in ISOLATING and one_process and len(fmus) == 1:
        if "--isolate" in argv or pool.isolated_by_default(fmus[0]):
            pool.prestart(fmus[0])


def _run(argv: Sequence[str]) -> int:
    from .. import results

    parser = build_parser(_subcommand(argv))
    args = parser.parse_args(argv)
    _configure_logging(args.verbose)
    formats = results.figure_formats
    try:
        results.set_figure_formats([f.strip().lower() for f in args.figures.split(",") if f.strip()])
    except ValueError as exc:
        parser.error(f"--figures {args.figures}: {exc}")
    shown = warnings.showwarning
    warnings.showwarning = _show_warning  # one line per warning, through logging
    try:
        return args.run(args)
    except argparse.ArgumentTypeError as exc:
        parser.error(str(exc))
    except (FmuError, ResultExistsError, FigureError) as exc:
        print(f"fmubif {args.command}: error: {exc}", file=sys.stderr)
        return 1
    finally:
        warnings.showwarning = shown
        results.set_figure_formats(formats)  # for this command only (main may run again)
