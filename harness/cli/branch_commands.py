"""`fmubif continue` (one equilibrium branch), `fmubif sweep` (one per value of a second
parameter, and the Hopf curves through them) and `fmubif cycles` (the limit cycles born at a
branch's Hopf points). Argument parsing only: the work is in `harness.analysis`,
`harness.hopf_curves` and `harness.cycles`.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from continuation import format_special_table

from .. import cycles
from ..analysis import (BranchRequest, BranchRun, SweepRun, branch_settings, hopf_table,
                        no_hopf_reason, run_branch, run_sweep, sweep_document, sweep_values,
                        write_branch, write_sweep)
from ..errors import FmuError
from ..figure_process import figure_process
from ..results import refuse_existing
from ..settle import SettleOptions
from .arguments import (add_fmu_and_values, add_isolation_arguments, add_output_arguments,
                        add_resume_arguments, add_settle_arguments, default_plan, fmu_and_values,
                        isolation_options, parallel, parse_range, prepare_out, settle_options,
                        start_worker_early)
from .command import Command, interruptible

if TYPE_CHECKING:
    from continuation import CycleBranch

# ---- continue and sweep --------------------------------------------------------------------

def _add_branch_arguments(parser: argparse.ArgumentParser, resumable: bool = False) -> None:
    plan = default_plan()
    add_fmu_and_values(parser)
    parser.add_argument("--param", help=f"the continuation parameter (any input, parameter or "
                        f"state of the FMU; without an FMU: {plan.parameter})")
    parser.add_argument("--start", type=float, help=f"first value, settled there (without an "
                        f"FMU: {plan.start:g})")
    parser.add_argument("--stop", type=float, help=f"last value, label UZ (without an FMU: "
                        f"{plan.stop:g})")
    parser.add_argument("--points", type=int, default=BranchRequest.points,
                        help="point budget per branch (default %(default)s)")
    parser.add_argument("--plot-state", default=None,
                        help="state drawn against the parameter (default: the norm of x; "
                             f"without an FMU: {plan.plot_state})")
    add_settle_arguments(parser, " (where the branch starts)")
    add_isolation_arguments(parser)
    add_output_arguments(parser)
    if resumable:
        add_resume_arguments(parser)


def _request(args: argparse.Namespace) -> BranchRequest:
    fmu, values = fmu_and_values(args)
    plan = default_plan()
    if args.fmu is None:
        args.param = args.param or plan.parameter
        args.start = plan.start if args.start is None else args.start
        args.stop = plan.stop if args.stop is None else args.stop
        args.plot_state = args.plot_state or plan.plot_state
    missing = [f"--{n}" for n in ("param", "start", "stop") if getattr(args, n) is None]
    if missing:
        raise argparse.ArgumentTypeError(f"{' and '.join(missing)} needed with an FMU of your own")
    _check_range(args.start, args.stop)
    if args.points < 2:
        raise argparse.ArgumentTypeError(f"--points {args.points}: a branch needs at least 2 points")
    args.plot_state = args.plot_state or "norm"
    return BranchRequest(fmu=fmu, parameter=args.param, start=args.start, stop=args.stop,
                         values=values, points=args.points,
                         settle=settle_options(args, plan.settle if args.fmu is None else SettleOptions()),
                         isolate=args.isolate, isolation=isolation_options(args))


def _check_range(start: float, stop: float) -> None:
    """A branch runs between two different finite values."""
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise argparse.ArgumentTypeError(f"--start {start:g} and --stop {stop:g} must be finite")
    if start == stop:
        raise argparse.ArgumentTypeError(f"--start and --stop are both {start:g}: a branch needs "
                                         "a range to run over")


def _ended_early(runs: list[BranchRun], command: str) -> int:
    """Exit code 2 and a message for every branch that stopped short of its bound (failed,
    or out of points); its points are kept."""
    short = [r.branch for r in runs
             if not r.branch.success or r.branch.diagnostics.get("end") == "budget"]
    for b in short:
        fixed = ", ".join(f"{k}={v:g}" for k, v in b.fixed.items())
        hint = "; more with --points" if b.success else ""
        print(f"fmubif {command}: branch ({fixed}) stopped early: {b.message}{hint}; "
              f"its {len(b.points)} points are kept", file=sys.stderr)
    return 2 if short else 0


@interruptible
def run_continue(args: argparse.Namespace) -> int:
    # the worker and the plotting process start first: they import while this process checks
    start_worker_early(args)
    with figure_process() as figures:
        request = _request(args)
        refuse_existing(args.out / "branch.json", overwrite=args.overwrite)  # before the computation
        run = run_branch(request, progress=not args.quiet)
        written = write_branch(run, args.out, y=args.plot_state, overwrite=args.overwrite,
                               figures=figures)
    if not args.quiet:
        print(format_special_table(run.branch))
        print(f"{len(run.branch.points)} points; {run.branch.message}; wrote "
              + ", ".join(str(p) for p in written))
    return _ended_early([run], "continue")


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    _add_branch_arguments(parser, resumable=True)
    parser.add_argument("--across", type=parse_range, required=True, metavar="NAME=LO:HI:N",
                        help="the second parameter: one branch at each of N values from LO to HI")
    parser.add_argument("--hopf-curves", action="store_true",
                        help="continue every Hopf point found as a curve in (--param, --across), "
                             "within the two ranges: hopf_curve_<k>.json and hopf_curves.png")


@interruptible
def run_sweep_command(args: argparse.Namespace) -> int:
    across, lo, hi, count = args.across
    jobs = parallel(args)
    if jobs.jobs == 1 and jobs.scheduler is None:  # else the branches run in other processes
        start_worker_early(args)
    with figure_process() as figures:
        request = _request(args)
        values = sweep_values(lo, hi, count)
        prepare_out(args, "sweep", {**branch_settings(request), "across": across,
                                    "across_values": values})
        sweep = run_sweep(request, across, values, progress=not args.quiet, out=args.out,
                          overwrite=args.overwrite, parallel=jobs, resume=args.resume)
        written = write_sweep(sweep, args.out, overwrite=args.overwrite or args.resume,
                              figures=figures)
    curves_code = 0
    if args.hopf_curves:
        curve_files, curves_code = _sweep_curves(args, request, sweep, (lo, hi), jobs.jobs)
        written += curve_files
    if not args.quiet:
        print(hopf_table([r.branch for r in sweep.runs], across=across))
        if sweep.resumed:
            print(f"resumed {len(sweep.resumed)} finished branches, computed "
                  f"{count - len(sweep.resumed)}")
        print("wrote " + ", ".join(str(p) for p in written))
    for failure in sweep.failed:
        print(f"fmubif sweep: no branch at {across} = {failure[across]:g}: {failure['error']}",
              file=sys.stderr)
    return max(_ended_early(sweep.runs, "sweep"), 2 if sweep.failed else 0, curves_code)


def _sweep_curves(args: argparse.Namespace, request: BranchRequest, sweep: SweepRun,
                  levels: tuple[float, float], jobs: int) -> tuple[list[Path], int]:
    """The Hopf curves of the sweep, written, with a line for each that failed or could not
    start (exit code 2) or, without any Hopf point, why there are none."""
    from ..hopf_curves import CurveRequest, hopf_curves, write_hopf_curves  # only when asked

    across = sweep.across
    bounds = ((min(request.start, request.stop), max(request.start, request.stop)), levels)
    curves, no_curve = hopf_curves(request, sweep, CurveRequest(bounds=bounds), jobs=jobs)
    written = write_hopf_curves(curves, sweep_document(sweep), args.out,
                                overwrite=args.overwrite or args.resume)
    if not args.quiet:
        for k, curve in enumerate(curves, 1):
            print(f"Hopf curve {k}: {len(curve.points)} points, {curve.message}")
        if not curves and not no_curve and sweep.runs:
            print(f"no Hopf curves: {no_hopf_reason([r.branch for r in sweep.runs])}")
    failed = [(k, curve) for k, curve in enumerate(curves, 1) if not curve.success]
    for k, curve in failed:  # the curve's message says where and why
        print(f"fmubif sweep: Hopf curve {k} failed: {curve.message}; its {len(curve.points)} "
              "points are kept", file=sys.stderr)
    for f in no_curve:
        print(f"fmubif sweep: no Hopf curve from {args.param} = {f[args.param]:g}, "
              f"{across} = {f[across]:g}: {f['error']}", file=sys.stderr)
    return written, 2 if no_curve or failed else 0


# ---- cycles ---------------------------------------------------------------------------------

def add_cycles_arguments(parser: argparse.ArgumentParser) -> None:
    options = cycles.FamilyOptions()
    parser.add_argument("branch", type=Path, metavar="BRANCH_DIR",
                        help="the folder of a `fmubif continue` result: its branch.json names the "
                             "FMU, the parameter, the fixed values and the Hopf points")
    parser.add_argument("--hopf", type=int, action="append", default=[], metavar="K",
                        help="continue the family of the K-th Hopf point of the branch only "
                             "(1, 2, ...; repeatable; default: every Hopf point but those where "
                             "an earlier family ended, whose orbits it has traced already)")
    parser.add_argument("--points", type=int, default=options.points,
                        help="point budget per family (default %(default)s; a family out of "
                             "points goes on with --resume and a larger budget)")
    parser.add_argument("--ntst", type=int, default=options.ntst,
                        help="mesh intervals per orbit (default %(default)s)")
    parser.add_argument("--ncol", type=int, default=options.ncol,
                        help="collocation points per interval (default %(default)s)")
    parser.add_argument("--plot-state", default=None,
                        help="state whose amplitude cycles.png draws (default: the branch's "
                             "plotted state, else the first state)")
    parser.add_argument("--fmu", type=Path, default=None,
                        help="the branch's FMU, if it moved (its GUID must be the recorded one)")
    add_isolation_arguments(parser)
    add_output_arguments(parser)
    add_resume_arguments(parser)


def _budget_hint(family: "CycleBranch") -> str:
    """What to do about a family out of points: more of them, unless it is vertical (a
    degenerate Hopf point), which no budget ends."""
    from ..study_cycles import vertical_spread  # the table's module, not at start-up

    spread = vertical_spread(family)
    if spread is None:
        return "; more with --resume and a larger --points"
    return (f"; it is vertical: {family.parameter} stays within {spread:.2g} of "
            f"{family.points[0].p:.6g} while the amplitude grows (a degenerate Hopf point, as "
            "a linear centre's), so more points will not end it, and its orbits are neutral "
            "whatever their stability says")


@interruptible
def run_cycles_command(args: argparse.Namespace) -> int:
    source = cycles.read_branch(args.branch, args.fmu)
    if not source.hopf_points:
        raise FmuError(source.path, f"{no_hopf_reason([source.branch])}: no limit cycles are "
                       "born on it")
    try:
        ks = cycles.select_hopf(source, args.hopf)
        state = source.plot_state(args.plot_state)
        options = cycles.FamilyOptions(points=args.points, ntst=args.ntst, ncol=args.ncol)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    prepare_out(args, "cycles", cycles.settings(source, ks, options, args.isolate))
    # every Hopf point by default, but not one where an earlier family ended (the same
    # orbits traced back); the Hopf points named with --hopf each start their own
    result = cycles.run_in_order(source, ks, args.out, options, args.resume, parallel(args),
                                 not args.quiet, args.isolate, isolation_options(args),
                                 skip_shared=not args.hopf)
    written = [cycles.family_file(args.out, k) for k in sorted(result.families)]
    written += cycles.write_figure(source, result.families, state, args.out, overwrite=True)
    if not args.quiet:
        for k, family in sorted(result.families.items()):
            print(cycles.describe(k, family))
        for k, by in sorted(result.shared.items()):
            print(f"HB {k}: the family of HB {by} ends here, so it starts none (the same "
                  f"orbits backwards; --hopf {k} traces them from here)")
        print("wrote " + ", ".join(str(p) for p in written))
    short = [k for k, family in result.families.items() if cycles.ended_early(family)]
    for k in sorted(short):
        family = result.families[k]
        hint = _budget_hint(family) if family.success else ""
        print(f"fmubif cycles: the family of HB {k} stopped early: {family.message}{hint}; its "
              f"{len(family.points)} points are kept", file=sys.stderr)
    for k, error in sorted(result.failed.items()):
        print(f"fmubif cycles: no family from HB {k}: {error}", file=sys.stderr)
    return 2 if short or result.failed else 0


COMMANDS = [
    Command("continue", "continue one equilibrium branch: stability, Hopf and fold points",
            _add_branch_arguments, run_continue),
    Command("sweep", "one branch per value of a second parameter: the stability boundary",
            add_sweep_arguments, run_sweep_command),
    Command("cycles", "the limit cycles born at the Hopf points of a `continue` result: "
            "amplitude, period and Floquet multipliers against the parameter",
            add_cycles_arguments, run_cycles_command),
]
