"""The arguments several commands share, each defined once: the FMU and its --set values,
--out/--overwrite, --resume/--jobs/--scheduler, the settling and isolation options, the
parsers of NAME=VALUE, NAME=LO:HI:N and seconds, and the checks and messages several commands
give (an FMU without states, branches without a Hopf point).

A parser raises argparse.ArgumentTypeError with the message the user sees; `harness.cli.main`
turns one raised while a command runs into a usage error (exit code 2) too.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path
from typing import Optional, Sequence

from ..errors import FmuError
from ..fmi import pool
from ..fmi.archive import check_fmu
from ..fmi.embedded import DEFAULT_MODEL, embedded_fmu
from ..fmi.isolation import IsolationOptions
from ..parallel import Parallel
from ..resume import prepare_folder
from ..settle import SettleOptions
from ..study import PLANS, StudyPlan
from ..timedomain import IntegratorOptions

# ---- parsers ---------------------------------------------------------------------------------

def parse_assignment(text: str) -> tuple[str, float]:
    """'NAME=VALUE' -> (NAME, float(VALUE)); an argparse error message otherwise."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{name}: value {value.strip()!r} is not a number (in {text!r})") from None


def assignments(pairs: Sequence[tuple[str, float]], flag: str = "--set") -> dict[str, float]:
    """The values of a repeated NAME=VALUE option; a name given twice is an error."""
    values: dict[str, float] = {}
    for name, value in pairs:
        if name in values:
            raise argparse.ArgumentTypeError(f"{flag} {name} given twice")
        values[name] = value
    return values


def parse_range(text: str) -> tuple[str, float, float, int]:
    """'NAME=LO:HI:N' -> (NAME, LO, HI, N)."""
    name, sep, rest = text.partition("=")
    parts = rest.split(":")
    if not sep or not name.strip() or len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected NAME=LO:HI:N, got {text!r}")
    try:
        lo, hi, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: LO and HI must be numbers and N an integer "
                                         f"(in {text!r})") from None
    if count < 1:
        raise argparse.ArgumentTypeError(f"{name}: N must be at least 1 (in {text!r})")
    return name.strip(), lo, hi, count


def parse_seconds(text: str) -> float:
    """Positive, finite seconds."""
    try:
        seconds = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not (seconds > 0 and math.isfinite(seconds)):
        raise argparse.ArgumentTypeError(f"expected positive seconds, got {text!r}")
    return seconds


# ---- the FMU, its values and the output folder -------------------------------------------------

def add_set_argument(parser: argparse.ArgumentParser, help: str, flag: str = "--set",
                     dest: str = "assignments") -> None:
    """A repeatable NAME=VALUE option, read back with `assignments(args.<dest>)`."""
    parser.add_argument(flag, dest=dest, metavar="NAME=VALUE", type=parse_assignment,
                        action="append", default=[], help=help)


def default_plan() -> StudyPlan:
    """The study plan of the embedded model a command uses when given no FMU."""
    return PLANS[DEFAULT_MODEL]


def add_fmu_and_values(parser: argparse.ArgumentParser) -> None:
    """An optional FMU (default: the embedded model) and --set, read with `fmu_and_values`."""
    plan = default_plan()
    defaults = ", ".join(f"{k}={v:g}" for k, v in plan.values.items())
    parser.add_argument("fmu", type=Path, nargs="?", default=None,
                        help=f"an .fmu file or extracted folder (default: the embedded "
                             f"{DEFAULT_MODEL}, with {defaults or 'its own values'})")
    add_set_argument(parser, "fix a parameter or input; repeatable")


def fmu_and_values(args: argparse.Namespace) -> tuple[Path, dict[str, float]]:
    """The FMU and the fixed values: without an FMU, the default model and its plan's values
    (each replaceable with --set)."""
    given = assignments(args.assignments)
    if args.fmu is None:
        return embedded_fmu(), {**default_plan().values, **given}
    require_states(args.fmu)  # before any work, not in every branch or run
    return args.fmu, given


def require_states(fmu: Path) -> None:
    """An FmuError naming `fmu` if it has no continuous states."""
    if not check_fmu(fmu).derivatives:
        raise FmuError(fmu, "it has no continuous states (no <Derivatives>): there is no "
                       "equilibrium to settle, continue or verify")


def add_output_arguments(parser: argparse.ArgumentParser, what: str = "the result files",
                         default: Optional[Path] = None) -> None:
    """--out (required unless there is a default) and --overwrite."""
    if default is None:
        parser.add_argument("--out", type=Path, required=True, help=f"folder for {what}")
    else:
        parser.add_argument("--out", type=Path, default=default,
                            help=f"folder for {what} (default %(default)s)")
    parser.add_argument("--overwrite", action="store_true", help="replace existing results")


def add_resume_arguments(parser: argparse.ArgumentParser, jobs: int = 1,
                         jobs_help: str = "worker processes, each with its own FMU instance "
                                          "(default %(default)s)") -> None:
    """--resume, --jobs and --scheduler of a resumable command (read with `parallel`)."""
    parser.add_argument("--resume", action="store_true",
                        help="finish an interrupted run in --out: keep its finished pieces, "
                             "compute the rest (the settings must be the same)")
    parser.add_argument("--jobs", type=int, default=jobs, metavar="N", help=jobs_help)
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="run the work on the Dask distributed cluster at ADDRESS "
                             "(e.g. tcp://host:8786) instead of local processes")


def prepare_out(args: argparse.Namespace, command: str, settings: dict) -> None:
    """The manifest of a resumable command's --out: checked with --resume, written otherwise
    (refused when the folder holds earlier work and neither --resume nor --overwrite)."""
    prepare_folder(args.out, command, settings, args.resume, args.overwrite)


def parallel(args: argparse.Namespace) -> Parallel:
    """Where the pieces of a resumable command run (--jobs, --scheduler)."""
    if args.jobs < 1:
        raise argparse.ArgumentTypeError(f"--jobs must be at least 1, got {args.jobs}")
    return Parallel(jobs=args.jobs, scheduler=args.scheduler)


# ---- settling and isolation ------------------------------------------------------------------

def add_settle_arguments(parser: argparse.ArgumentParser, what: str = "") -> None:
    """How an equilibrium is found (settle, and the start of every branch of continue,
    sweep and study): unset options keep the defaults (an embedded model's: its plan's)."""
    group = parser.add_argument_group(f"settling{what}",
                                      "Newton from the start values first; a time simulation "
                                      "only when it fails, then Newton from its best state")
    group.add_argument("--newton-first", action=argparse.BooleanOptionalAction, default=None,
                       help=f"try Newton from the start values before simulating (default "
                            f"{'yes' if SettleOptions.newton_first else 'no'}; --no-newton-first: "
                            "simulate the touchdown first)")
    group.add_argument("--t-max", type=float, default=None, metavar="SECONDS",
                       help=f"longest simulated time; 0: Newton alone (default {SettleOptions.t_max:g})")
    group.add_argument("--tol", type=float, default=None,
                       help="the simulation has settled when every |derivative|/nominal is below "
                            f"this, 1/s (default {SettleOptions.tol:g})")
    group.add_argument("--method", choices=("BDF", "Radau"), default=None,
                       help=f"stiff integrator (default {IntegratorOptions.method})")


def settle_options(args: argparse.Namespace, base: SettleOptions = SettleOptions()) -> SettleOptions:
    """`base` with the settling options given on the command line."""
    given = {name: getattr(args, name) for name in ("newton_first", "t_max", "tol")
             if getattr(args, name) is not None}
    if args.method is not None:
        given["integrator"] = replace(base.integrator, method=args.method)
    try:
        return replace(base, **given)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"settling: {exc}") from None


def add_isolation_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--isolate", action=argparse.BooleanOptionalAction, default=None,
                        help="run the FMU in a worker process, so that its crash or hang cannot "
                             "stop the analysis (default: only FMUs not built by fmubif)")
    parser.add_argument("--call-timeout", type=float, default=IsolationOptions.call_timeout,
                        metavar="SECONDS",
                        help="time limit of one call into an isolated FMU (default %(default)s)")


def isolation_options(args: argparse.Namespace) -> IsolationOptions:
    return IsolationOptions(call_timeout=args.call_timeout)


def start_worker_early(args: argparse.Namespace) -> None:
    """Start the isolation worker of the command's FMU now, if it will be isolated, so that its
    start overlaps the command's own imports and checks (the command's `shared_workers` scope
    hands it to the first system of that FMU)."""
    fmu = args.fmu if args.fmu is not None else embedded_fmu()
    if args.isolate or (args.isolate is None and pool.isolated_by_default(fmu)):
        pool.prestart(fmu)
