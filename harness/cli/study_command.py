"""`fmubif study`: the whole stability study, on an embedded model with its plan or on any FMU
as a study file describes it. Argument parsing only: the work is in `harness.study`.
"""
from __future__ import annotations

import argparse
import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Optional

from ..analysis import no_hopf_reason
from ..errors import StudyFileError
from ..fmi.embedded import DEFAULT_MODEL, embedded_fmu
from ..study import PLANS, StudyPlan, plan_with, run_study
from ..study_cycles import CYCLES
from ..study_file import read_config, write_config
from ..study_second import second_fmu
from .arguments import (add_output_arguments, add_resume_arguments, add_set_argument,
                        add_settle_arguments, assignments, parallel, parse_range, require_states,
                        settle_options)
from .command import Command, interruptible


def add_study_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", choices=sorted(PLANS), default=None,
                        help=f"embedded model to study (default {DEFAULT_MODEL})")
    parser.add_argument("--config", type=Path, default=None, metavar="FILE",
                        help="a study file (TOML) describing the study of any FMU: the FMU, "
                             "the parameters, ranges, fixed settings, verdict output and solver "
                             "options (start from --write-config)")
    parser.add_argument("--write-config", action="store_true",
                        help="print the model's study (with --across/--grid applied) as a "
                             "study file and exit")
    parser.add_argument("--across", type=parse_range, default=None, metavar="NAME=LO:HI:N",
                        help="another sweep than the model's (NAME must be its second parameter)")
    parser.add_argument("--grid", type=parse_range, action="append", default=[],
                        metavar="NAME=LO:HI:N",
                        help="another time-domain grid than the model's: twice, parameter then "
                             "second parameter")
    parser.add_argument("--hopf-curves", action=argparse.BooleanOptionalAction, default=None,
                        help="continue the sweep's Hopf points as curves in both parameters and "
                             "draw the boundary from them (default: the plan's, yes)")
    parser.add_argument("--cycles", choices=CYCLES, default=None,
                        help="limit cycles (the shimmy amplitude) born at the Hopf points of: "
                             "the one branch (drawn above it in branch.png), every branch of the "
                             "sweep too (and amplitude_map.png), or none (default: the plan's, "
                             "branch)")
    parser.add_argument("--boundary-runs", type=_levels, default=None, metavar="N",
                        help="time-domain runs either side of the Hopf curves at N levels of the "
                             "second parameter, 0 for none (default: the plan's, 3)")
    parser.add_argument("--boundary-margin", type=_fraction, default=None, metavar="FRACTION",
                        help="how far either side of a curve those runs sit, relative to the "
                             "parameter there (default: the plan's, 0.02)")
    parser.add_argument("--second-model", default=None, metavar="NAME|PATH",
                        help="another FMU with the same parameters (an embedded model, e.g. "
                             "NoseGearModes10, or a path): its sweep and Hopf curves in "
                             "OUT/second/, both boundaries in boundary_compare.png and report.md")
    add_set_argument(parser, "a setting of the second model that differs from the study's; "
                             "repeatable", flag="--second-set", dest="second_set")
    add_output_arguments(parser, default=Path("out/study"))
    add_resume_arguments(parser, jobs=os.cpu_count() or 1,
                         jobs_help="worker processes for branches and runs (default: one per "
                                   "CPU, %(default)s here; the results do not depend on it)")
    add_settle_arguments(parser, " (where each branch starts; the plan's or study file's "
                                    "[settle] otherwise)")


def _levels(text: str) -> int:
    try:
        count = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of levels, got {text!r}") from None
    if count < 0:
        raise argparse.ArgumentTypeError(f"expected 0 (no runs) or more levels, got {text!r}")
    return count


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a fraction such as 0.02, got {text!r}") from None
    if not 0 < value < 0.5:
        raise argparse.ArgumentTypeError(f"expected a fraction in (0, 0.5), got {text!r}")
    return value


def _boundary_options(args: argparse.Namespace, plan: StudyPlan) -> StudyPlan:
    """`plan` with the runs beside the curves and the second model the arguments ask for."""
    second_values = assignments(args.second_set, "--second-set")
    if second_values and not (args.second_model or plan.second_model):
        raise argparse.ArgumentTypeError("--second-set: give --second-model too")
    if args.second_model is not None:
        try:
            second_fmu(args.second_model)  # a clear error now, not after the first model's study
        except FileNotFoundError as exc:
            raise argparse.ArgumentTypeError(f"--second-model: {exc}") from None
    try:
        return replace(plan, boundary_runs=plan.boundary_runs if args.boundary_runs is None
                       else args.boundary_runs,
                       boundary_margin=args.boundary_margin or plan.boundary_margin,
                       second_model=args.second_model or plan.second_model,
                       second_values=second_values or plan.second_values)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _study_plan(args: argparse.Namespace, plan: StudyPlan) -> StudyPlan:
    """`plan` with the sweep of --across and the grid of --grid."""
    sweep = grid = None
    if args.across is not None:
        name, lo, hi, n = args.across
        if name != plan.across:
            raise argparse.ArgumentTypeError(f"--across {name}: the {plan.model} study sweeps "
                                             f"{plan.across}")
        sweep = (lo, hi, n)
    if args.grid:
        names = [g[0] for g in args.grid]
        if names != [plan.parameter, plan.across]:
            raise argparse.ArgumentTypeError(f"--grid: give {plan.parameter}=LO:HI:N then "
                                             f"{plan.across}=LO:HI:N, got {names}")
        grid = tuple(g[1:] for g in args.grid)
    return plan_with(plan, sweep, grid)


def _check_study(plan: StudyPlan, fmu: Path, config: Optional[Path]) -> None:
    """What would fail only after work was done, and leave a manifest behind: an FMU (or
    second model) without states, a sweep over the primary parameter itself."""
    for path in [fmu] + ([second_fmu(plan.second_model)] if plan.second_model else []):
        require_states(path)
    if config is not None and plan.across == plan.parameter:
        raise StudyFileError(config, f"key 'across': {plan.across!r} is the primary parameter "
                             "('parameter') too; the sweep needs a second parameter")


def _no_hopf_line(plan: StudyPlan, out: Path) -> Optional[str]:
    """Why the study has no Hopf curves or limit cycles (those it asked for), when no branch
    has a Hopf point."""
    from continuation import Branch

    missing = [what for what, asked in (("Hopf curves", plan.hopf_curves),
                                        ("limit cycles", plan.cycles != "none")) if asked]
    if not missing:
        return None
    docs = [json.loads((out / "branch.json").read_text(encoding="utf-8")),
            *json.loads((out / "sweep.json").read_text(encoding="utf-8"))["branches"]]
    branches = [Branch.from_dict(doc) for doc in docs]
    if any(b.special_of("HB") for b in branches):
        return None
    return f"no {' and no '.join(missing)}: {no_hopf_reason(branches)}"


@interruptible
def run_study_command(args: argparse.Namespace) -> int:
    if args.config is not None:
        if args.model is not None:
            raise argparse.ArgumentTypeError("--model and --config: the study file names the FMU")
        if args.write_config:
            raise argparse.ArgumentTypeError("--write-config prints an embedded model's study; "
                                             "without --config")
        fmu, plan = read_config(args.config)
    else:
        plan = PLANS[args.model or DEFAULT_MODEL]
        fmu = embedded_fmu(plan.model)
    plan = replace(_study_plan(args, plan), settle=settle_options(args, plan.settle),
                   cycles=args.cycles or plan.cycles,
                   hopf_curves=plan.hopf_curves if args.hopf_curves is None else args.hopf_curves)
    plan = _boundary_options(args, plan)
    if args.write_config:
        print(write_config(plan, fmu), end="")
        return 0
    _check_study(plan, fmu, args.config)
    report = run_study(args.out, model=plan.model, progress=not args.quiet,
                       overwrite=args.overwrite, parallel=parallel(args), resume=args.resume,
                       plan=plan, fmu=fmu)
    if not args.quiet:
        print(report.read_text(encoding="utf-8"))
        why = _no_hopf_line(plan, args.out)
        if why is not None:
            print(why)
        print(f"wrote {report} and the files beside it")
    return 0


COMMANDS = [
    Command("study", "the whole stability study on an embedded model with its defaults, or "
            "on any FMU as a study file describes it (--config)",
            add_study_arguments, run_study_command),
]
