"""harness.cli: the `fmubif` command line, one module per family of subcommands.

    program           the parser, logging, and how errors end a command (exit codes)
    command           `Command` (name, help, arguments, run) and `interruptible`
    arguments         the arguments several commands share, each defined once
    fmu_commands      info, settle
    branch_commands   continue, sweep, cycles
    verify_command    verify
    plot_command      plot
    study_command     study
    compare_command   compare

A new subcommand is a `Command` in a module's COMMANDS, named in `program.COMMAND_MODULES`;
its `run` only parses and calls the analyses of `harness` (only `harness.__main__` imports
this package).
"""
from __future__ import annotations

from .program import main

__all__ = ["main"]
