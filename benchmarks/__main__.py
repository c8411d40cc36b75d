"""`python -m benchmarks`: measure, print a table, write benchmarks/results.md.

Benchmarks are not tests: they print ratios measured side by side in one run and never
fail on timing. Continuation accuracy against closed forms: benchmarks/bench_continuation.py.

`python -m benchmarks boundary timedomain` runs only those measurements and prints them
without rewriting results.md; `--fmus DIR` measures the FMUs in DIR (e.g. a build of one's
own) instead of the embedded ones, where DIR has them.
"""
from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

from . import boundary, branches, chain, command, cycles, fmu_calls, models, timedomain
from .table import markdown

MEASUREMENTS = {"fmu_calls": fmu_calls.run, "chain": chain.run, "command": command.run,
                "branches": branches.run, "timedomain": timedomain.run, "boundary": boundary.run,
                "cycles": cycles.run}


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument("only", nargs="*", metavar="NAME",
                        help=f"measure only these ({', '.join(MEASUREMENTS)}); results.md is then left alone")
    parser.add_argument("--fmus", type=Path, help="folder of FMUs measured instead of the embedded ones")
    args = parser.parse_args()
    unknown = set(args.only) - set(MEASUREMENTS)
    if unknown:
        parser.error(f"unknown measurement(s) {', '.join(sorted(unknown))}; choose from {', '.join(MEASUREMENTS)}")
    if args.fmus:
        os.environ[models.ENV] = str(args.fmus.resolve())
    rows = [row for name, run in MEASUREMENTS.items() if not args.only or name in args.only for row in run()]
    table = markdown(rows)
    print(table)
    if args.only:
        return
    source = f" with the FMUs of {args.fmus} where it has them" if args.fmus else ""
    header = (f"# Benchmarks\n\nMeasured {time.strftime('%Y-%m-%d %H:%M')} on {platform.machine()}, "
              f"Python {platform.python_version()}{source}; `python -m benchmarks` rewrites this file.\n\n")
    (Path(__file__).parent / "results.md").write_text(header + table + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
