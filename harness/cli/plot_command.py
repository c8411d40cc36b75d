"""`fmubif plot`: redraw every figure of a result folder from its result files (`harness.plots`)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .command import Command


def add_plot_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=Path, help="a result folder of continue, sweep, verify, cycles "
                        "or study (branch.json, sweep.json, verify.json, cycles_<k>.json)")


def run_plot(args: argparse.Namespace) -> int:
    try:
        from ..plots import draw_all

        written = draw_all(args.folder)
    except FileNotFoundError as exc:
        print(f"fmubif plot: error: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        print("wrote " + ", ".join(str(p) for p in written))
    return 0


COMMANDS = [
    Command("plot", "redraw every figure of a result folder from its result files",
            add_plot_arguments, run_plot),
]
