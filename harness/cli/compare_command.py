"""`fmubif compare`: two FMUs (or two stored branches) that claim to model the same system.

Argument parsing only: the comparisons, their table and files are in `harness.compare`, the
figure in `harness.plots`.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..analysis import BranchRequest
from ..compare import (DIFFERENT, CompareRequest, Comparison, Sampling, Tolerances, compare_fmus,
                       compare_stored, format_table, result_files, write_files)
from ..errors import closest_names
from ..mapping import MappingFile, load_mapping
from ..results import refuse_existing
from .arguments import add_output_arguments, add_set_argument, assignments
from .command import Command

EPILOG = f"""\
B is compared in A's names, state order and units: states and parameters are matched by
name, or through the mapping file (TOML, tables [states] and [parameters], B = scale * A +
offset; see harness/mapping.py and tests/fixtures/trailing_wheel_deg.map.toml).

Each FMU keeps its own start values except those given: --set (A's names and units) goes to
both, --set-a to A only, --set-b (B's names) to B only. The matched parameter values that
differ are listed.

Two numbers agree when |a - b| <= atol + rtol * scale; the scale is max(|x|, nominal) for
equilibria, the largest |derivative| / nominal of each state, the spectral radius for
eigenvalues, max(|p|, the branch's span) for special points, |omega| for omega.
The first Lyapunov coefficient depends on the scaling of the states: with scaled states
only its sign (the criticality) is compared.

Files in --out: compare.json (fmubif.compare/1); with branches compare.png/.pdf (both
branches, B in A's coordinates) and, computed from FMUs, branch_a/branch_b .json and .csv.

Exit codes: 0 agree within the tolerances, 1 error, 2 usage error,
{DIFFERENT} a difference exceeds the tolerances."""


def add_compare_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("fmus", type=Path, nargs="*", metavar="FMU",
                        help="the two FMUs A and B (or none, with two --branch)")
    parser.add_argument("--branch", type=Path, action="append", default=[], metavar="FILE",
                        help="a stored branch, .csv or branch.json; twice, instead of two FMUs")
    parser.add_argument("--map", type=Path, help="mapping file (TOML) from A's names to B's")
    parser.add_argument("--param",
                        help="continue both in this parameter of A (B's through the map)")
    parser.add_argument("--start", type=float, help="first value of --param (both settled there)")
    parser.add_argument("--stop", type=float, help="last value of --param")
    for flag, side in (("--set", "both, in A's names"), ("--set-a", "A only"),
                       ("--set-b", "B only, in B's names")):
        add_set_argument(parser, f"set a parameter or input in {side}; repeatable", flag,
                         dest=flag[2:].replace("-", "_"))
    parser.add_argument("--samples", type=int, default=Sampling.samples,
                        help="states where derivatives are compared, the equilibrium first "
                             "(default %(default)s)")
    parser.add_argument("--amplitude", type=float, default=Sampling.amplitude,
                        help="sampled states: equilibrium + amplitude * nominal * N(0, 1) "
                             "(default %(default)s)")
    parser.add_argument("--seed", type=int, default=Sampling.seed, help="seed of the samples "
                        "(default %(default)s)")
    parser.add_argument("--rtol", type=float, default=Tolerances.rtol,
                        help="relative tolerance (default %(default)g)")
    parser.add_argument("--atol", type=float, default=Tolerances.atol,
                        help="absolute tolerance of scaled derivatives and eigenvalues, 1/s "
                             "(default %(default)g)")
    parser.add_argument("--branch-tol", type=float, default=Tolerances.branch_tol,
                        help="largest distance between the branches in (p/span, x/scale), "
                             "and relative difference of l1 values (default %(default)g)")
    parser.add_argument("--points", type=int, default=BranchRequest.points,
                        help="point budget per branch (default %(default)s)")
    parser.add_argument("--plot-state", default="norm",
                        help="state of A drawn against the parameter (default: the norm of x)")
    add_output_arguments(parser)


def _mapping(args: argparse.Namespace) -> MappingFile:
    return load_mapping(args.map) if args.map is not None else MappingFile()


def _compare(args: argparse.Namespace) -> Comparison:
    tolerances = Tolerances(rtol=args.rtol, atol=args.atol, branch_tol=args.branch_tol)
    continued = [args.param, args.start, args.stop]
    if any(v is not None for v in continued) and None in continued:
        raise argparse.ArgumentTypeError("--param, --start and --stop go together")
    if args.branch:
        if len(args.branch) != 2 or args.fmus or args.param or args.set or args.set_a or args.set_b:
            raise argparse.ArgumentTypeError("give two FMUs, or exactly two --branch files "
                                             "(and then no --param or --set*)")
        return compare_stored(args.branch[0], args.branch[1], _mapping(args), tolerances)
    if len(args.fmus) != 2:
        raise argparse.ArgumentTypeError(f"give two FMUs A and B (got {len(args.fmus)}), "
                                         "or two --branch files")
    if args.samples < 1:
        raise argparse.ArgumentTypeError("--samples must be at least 1")
    request = CompareRequest(
        fmu_a=args.fmus[0], fmu_b=args.fmus[1], mapping=_mapping(args),
        values=assignments(args.set), values_a=assignments(args.set_a, "--set-a"),
        values_b=assignments(args.set_b, "--set-b"), parameter=args.param,
        start=args.start or 0.0, stop=args.stop or 0.0, points=args.points,
        sampling=Sampling(args.samples, args.amplitude, args.seed), tolerances=tolerances)
    return compare_fmus(request, progress=not args.quiet)


def run_compare(args: argparse.Namespace) -> int:
    with_branches = not args.branch and bool(args.param)
    refuse_existing(*result_files(args.out, with_branches), overwrite=args.overwrite)  # before the work
    comparison = _compare(args)
    states = comparison.branch_a.state_names if comparison.branch_a is not None else []
    if states and args.plot_state != "norm" and args.plot_state not in states:
        hint = closest_names(args.plot_state, states)
        raise argparse.ArgumentTypeError(f"--plot-state {args.plot_state!r}: not a state of A's "
                                         f"branch ({', '.join(states)})"
                                         + (f"; did you mean {hint[0]!r}?" if hint else ""))
    written = write_files(comparison, args.out, args.plot_state, args.overwrite)
    if not args.quiet:
        print(format_table(comparison))
        print("wrote " + ", ".join(str(p) for p in written))
    return 0 if comparison.passed else DIFFERENT


COMMANDS = [
    Command("compare", "compare two FMUs (or two stored branches) that model the same system",
            add_compare_arguments, run_compare),
]
