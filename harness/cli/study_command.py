"""`fmubif study`: the whole stability study, on an embedded model with its plan or on any FMU
as a study file describes it. Argument parsing only: the work is in `harness.study`.
"""
from __future__ import annotations

import argparse
import os
from dataclasses import replace
from pathlib import Path

from ..fmi.embedded import DEFAULT_MODEL, embedded_fmu
from ..study import PLANS, StudyPlan, plan_with, run_study
from ..study_cycles import CYCLES
from ..study_file import read_config, write_config
from .arguments import (add_output_arguments, add_resume_arguments, add_settle_arguments, parallel,
                        parse_range, settle_options)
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
    add_output_arguments(parser, default=Path("out/study"))
    add_resume_arguments(parser, jobs=os.cpu_count() or 1,
                         jobs_help="worker processes for branches and runs (default: one per "
                                   "CPU, %(default)s here; the results do not depend on it)")
    add_settle_arguments(parser, " (where each branch starts; the plan's or study file's "
                                    "[settle] otherwise)")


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
    if args.write_config:
        print(write_config(plan, fmu), end="")
        return 0
    report = run_study(args.out, model=plan.model, progress=not args.quiet,
                       overwrite=args.overwrite, parallel=parallel(args), resume=args.resume,
                       plan=plan, fmu=fmu)
    if not args.quiet:
        print(report.read_text(encoding="utf-8"))
        print(f"wrote {report} and the files beside it")
    return 0


COMMANDS = [
    Command("study", "the whole stability study on an embedded model with its defaults, or "
            "on any FMU as a study file describes it (--config)",
            add_study_arguments, run_study_command),
]
