"""What a subcommand is (`Command`) and how a long one ends when it is interrupted."""
from __future__ import annotations

import argparse
import functools
import sys
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Callable

from ..interrupt import Terminated, check_terminated, terminate_on_sigterm
from ..parallel import SchedulerError
from ..resume import ResumeError


@dataclass(frozen=True)
class Command:
    """A subcommand: `add_arguments(parser)` declares its arguments, `run(args)` does the work
    and returns the exit code."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def interruptible(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Exit 130 (Ctrl-C) or 143 (SIGTERM) with a message saying where the finished work is."""

    @functools.wraps(run)
    def wrapper(args: argparse.Namespace) -> int:
        where = f"finished results are in {args.out}" if getattr(args, "out", None) else ""
        hint = "; the same command with --resume finishes the rest" if hasattr(args, "resume") else ""
        try:
            with terminate_on_sigterm():
                code = run(args)
                check_terminated()  # a SIGTERM whose exception Python swallowed
                return code
        except KeyboardInterrupt:
            print(f"\nfmubif {args.command}: interrupted (Ctrl-C); {where}{hint}", file=sys.stderr)
            return 130
        except Terminated:
            print(f"fmubif {args.command}: terminated (SIGTERM); {where}{hint}", file=sys.stderr)
            return 143
        except BrokenProcessPool as exc:
            print(f"fmubif {args.command}: error: a worker process died ({exc}); {where}{hint}",
                  file=sys.stderr)
            return 1
        except (ResumeError, SchedulerError) as exc:
            print(f"fmubif {args.command}: error: {exc}", file=sys.stderr)
            return 1

    return wrapper
