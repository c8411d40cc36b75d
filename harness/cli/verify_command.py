"""`fmubif verify`: time-domain runs on a grid of one or two parameters, each classified s
(stable), u (unstable) or m (marginal). Argument parsing only: the work is in `harness.verify`.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace

from ..analysis import sweep_values
from ..verify import (AUTO, INTERFACES, VerifyOptions, VerifyRequest, check_axes, run_verify,
                      verify_settings, write_verify)
from .arguments import (add_fmu_and_values, add_isolation_arguments, add_output_arguments,
                        add_resume_arguments, default_plan, fmu_and_values, isolation_options,
                        parallel, parse_range, parse_seconds, prepare_out)
from .command import Command, interruptible


def parse_window(text: str) -> float:
    """'auto' -> AUTO (each run's window from its linearisation), else positive seconds."""
    return AUTO if text.strip().lower() == "auto" else parse_seconds(text)


def add_verify_arguments(parser: argparse.ArgumentParser) -> None:
    plan = default_plan()
    options = VerifyOptions()
    add_fmu_and_values(parser)
    (glo, ghi, gn), (alo, ahi, an) = plan.grid
    parser.add_argument("--grid", type=parse_range, action="append", default=[],
                        metavar="NAME=LO:HI:N",
                        help="a grid axis; once: a line of runs along one parameter; twice: the "
                             "x axis (continuation parameter), then the y axis of another "
                             f"(without an FMU: {plan.parameter}={glo:g}:{ghi:g}:{gn} "
                             f"and {plan.across}={alo:g}:{ahi:g}:{an})")
    parser.add_argument("--output", default=None,
                        help="state or variable whose oscillation is classified (default: the "
                             "first state)")
    parser.add_argument("--t-end", type=parse_window, default="auto", metavar="SECONDS|auto",
                        help="seconds simulated after the perturbation, the same for every run; "
                             "auto: each run's window from the eigenvalues at its equilibrium "
                             "(several periods, a few e-folds of growth or decay), continued "
                             "until the verdict is decided (default %(default)s)")
    parser.add_argument("--t-max", type=parse_seconds, default=options.window.t_max, metavar="SECONDS",
                        help="with --t-end auto, the longest window; a run still undecided "
                             "there is 'm' (default %(default)s)")
    parser.add_argument("--amplitude", type=float, default=options.amplitude,
                        help="perturbation relative to each state's nominal (default %(default)s)")
    parser.add_argument("--rate-tol", type=float, default=options.rate_tol,
                        help="with a fixed --t-end, |growth rate| in 1/s up to which a run is 'm' "
                             "(default %(default)s)")
    parser.add_argument("--touchdown", type=float, default=options.settle.t_max, metavar="SECONDS",
                        help="longest touchdown simulation before Newton finds the equilibrium "
                             "(default %(default)s)")
    parser.add_argument("--interface", choices=INTERFACES,
                        default=options.interface,
                        help="what integrates the perturbed run: the FMU itself (CoSimulation), "
                             "or fmubif on Model Exchange; auto: Co-Simulation where the FMU can "
                             "start it from a state (default %(default)s)")
    parser.add_argument("--tolerance", type=float, default=options.tolerance,
                        help="relative tolerance of a Co-Simulation run (default %(default)s)")
    add_isolation_arguments(parser)
    add_output_arguments(parser)
    add_resume_arguments(parser)


def _verify_request(args: argparse.Namespace) -> VerifyRequest:
    fmu, values = fmu_and_values(args)
    if args.fmu is None and not args.grid:
        plan = default_plan()
        (glo, ghi, gn), (alo, ahi, an) = plan.grid
        axes = ((plan.parameter, tuple(sweep_values(glo, ghi, gn))),
                (plan.across, tuple(sweep_values(alo, ahi, an))))
        options = plan.verify
    else:
        if not args.grid:
            raise argparse.ArgumentTypeError("--grid NAME=LO:HI:N needed (once or twice) with an "
                                             "FMU of your own")
        axes = tuple((name, tuple(sweep_values(lo, hi, n))) for name, lo, hi, n in args.grid)
        try:
            check_axes(axes)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"--grid: {exc}") from None
        window = replace(VerifyOptions().window, t_max=args.t_max)
        options = VerifyOptions(output=args.output, t_end=args.t_end, amplitude=args.amplitude,
                                rate_tol=args.rate_tol, window=window,
                                settle=replace(VerifyOptions().settle, t_max=args.touchdown))
    options = replace(options, interface=args.interface, tolerance=args.tolerance)
    values = {k: v for k, v in values.items() if k not in {name for name, _ in axes}}
    return VerifyRequest(fmu, axes, values, options, isolate=args.isolate,
                         isolation=isolation_options(args))


@interruptible
def run_verify_command(args: argparse.Namespace) -> int:
    request = _verify_request(args)
    prepare_out(args, "verify", verify_settings(request))
    result = run_verify(request, progress=not args.quiet, out=args.out, overwrite=args.overwrite,
                        parallel=parallel(args), resume=args.resume)
    written = write_verify(result, args.out, overwrite=args.overwrite or args.resume)
    names = [name for name, _ in request.axes]
    if not args.quiet:
        for r in result.runs:
            rate = "-" if r["growth_rate"] is None else f"{r['growth_rate']:+.4g} 1/s"
            window = f" {r['window']:.4g} s ({r['window_reason']})" if "window" in r else ""  # older runs: none
            print(" ".join(f"{n}={r[n]:<10g}" for n in names) + f" {r['verdict']}  {rate:<14}{window}")
        print("wrote " + ", ".join(str(p) for p in written))
    for failure in result.failed:
        at = ", ".join(f"{n} = {failure[n]:g}" for n in names)
        print(f"fmubif verify: no run at {at}: {failure['error']}", file=sys.stderr)
    return 2 if result.failed else 0


COMMANDS = [
    Command("verify", "time-domain runs on a grid of one or two parameters, each classified "
            "s (stable), u (unstable) or m (marginal)", add_verify_arguments, run_verify_command),
]
