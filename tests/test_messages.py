"""Messages reach the user once, named and readable: the warnings and FMU log lines of an isolated
worker come back to this process naming the FMU (and, for log lines, the FMI call); the model
description's validation warning comes once; -v shows fmubif's debug lines and not other
libraries'; a progress bar piped to a file or pipe has no terminal escapes; articles agree
with their nouns."""
from __future__ import annotations

import fcntl
import logging
import os
import struct
import termios
from pathlib import Path

import numpy as np
import pytest
from fixtures.faulty_fmu import faulty_fmu

from harness import cli
from harness.cli import fmu_commands
from harness.errors import BindingError, FmiCallError, NotSettableError, SlowBindingWarning
from harness.fmi.bindings import resolve_bindings
from harness.fmi.fmu import FmuModel
from harness.fmi.isolation import IsolatedFmuSystem
from harness.parallel import run_tasks
from harness.timedomain import integrate

CACHE = Path(__file__).parent / ".cache"
X0 = np.array([1.0, 0.0])


@pytest.fixture(scope="module")
def faulty() -> Path:
    return faulty_fmu(CACHE)


@pytest.fixture
def cli_logging():
    """cli.main configures logging for the whole process; the next tests get it back as it was."""
    loggers = [logging.getLogger(name) for name in ("", "fmubif", "harness", "continuation")]
    saved = [(logger, logger.level, logger.handlers[:]) for logger in loggers]
    yield
    for logger, level, handlers in saved:
        logger.setLevel(level)
        logger.handlers[:] = handlers


# ---- an isolated worker's messages ------------------------------------------------------------

def test_the_fixed_parameter_warning_of_an_isolated_fmu_reaches_this_process(faulty):
    with pytest.warns(SlowBindingWarning, match=r"Faulty\.fmu: parameter 'fault_at' is bound as a "
                                                 "fixed parameter.*resets and re-initialises"):
        with IsolatedFmuSystem(faulty, ["fault_at"]):
            pass


def test_an_fmu_log_line_of_an_isolated_fmu_names_the_fmu_and_the_fmi_call(faulty, caplog):
    with IsolatedFmuSystem(faulty, ["k"]) as system:
        with pytest.raises(FmiCallError) as info:
            system.f(X0, [-1.0])  # below k's declared min = 0
    function = info.value.function
    assert function.startswith("fmi2")
    [record] = [r for r in caplog.records if "k = -1 is outside its range" in r.getMessage()]
    assert (record.name, record.levelno) == ("harness.fmu.Faulty", logging.ERROR)
    assert f"(Faulty.fmu, in {function})" in record.getMessage()


# ---- each message once -------------------------------------------------------------------------

@pytest.mark.parametrize("isolate", ["--isolate", "--no-isolate"])
def test_the_validation_warning_comes_once(vendor_fmus, tmp_path, capsys, cli_logging, isolate):
    """Mass_Damper breaks fmpy's naming convention: the file is checked several times per
    command (and in the worker), the user hears of it once."""
    fmu = vendor_fmus["Mass_Damper"]
    assert cli.main(["-q", "settle", str(fmu), "--set", "f=500", "--out", str(tmp_path), isolate]) == 0
    err = capsys.readouterr().err
    assert err.count("fails fmpy's strict validation") == 1, err


# ---- -v: fmubif's debug lines, not other libraries' ----------------------------------------------

def test_verbose_shows_fmubif_debug_lines_and_not_other_libraries(vendor_fmus, capsys, cli_logging,
                                                                  monkeypatch):
    class Chatty(FmuModel):
        """Other libraries log at debug level while the command runs (matplotlib does on import)."""

        def __init__(self, *args, **kwargs) -> None:
            for name in ("matplotlib.font_manager", "PIL.PngImagePlugin", "fsspec", "asyncio"):
                logging.getLogger(name).debug("a debug line of %s", name)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(fmu_commands, "FmuModel", Chatty)
    assert cli.main(["-v", "info", str(vendor_fmus["Mass_Damper"])]) == 0
    err = capsys.readouterr().err
    assert "DEBUG harness.fmu.Mass_Damper: [logFmi2Call]" in err  # the FMU's own log, with -v
    assert "a debug line of" not in err


# ---- progress bars -----------------------------------------------------------------------------

class Decay:
    """x' = -x"""

    n = 1

    def f(self, x, p):
        return -x


def simulate(seconds: float) -> float:
    return integrate(Decay(), [1.0], [], seconds, progress=True, description="decay").x[0, -1]


def test_a_progress_bar_to_a_file_or_pipe_has_no_terminal_escapes(capsys, monkeypatch):
    # nested bars (a sweep's, a branch's simulation) are drawn with cursor movements
    run_tasks(simulate, [1.0, 2.0], lambda i, result: None, progress=True)
    assert "\x1b[" not in capsys.readouterr().err
    # on a terminal (of 80 columns: a new one has none) the bar is still drawn
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    with os.fdopen(slave, "w") as terminal, os.fdopen(master, "rb", buffering=0) as screen:
        monkeypatch.setattr("sys.stderr", terminal)
        simulate(1.0)
        terminal.flush()
        os.set_blocking(master, False)  # nothing drawn: no data, and no wait for it
        assert b"decay" in (screen.read(65536) or b"")


# ---- wording -----------------------------------------------------------------------------------

@pytest.mark.filterwarnings("ignore::harness.errors.FmuValidationWarning")
def test_articles_agree_with_their_nouns(vendor_fmus):
    with FmuModel(vendor_fmus["Mass_Damper"]) as model:
        with pytest.raises(NotSettableError, match="an Enumeration variable; only Real"):
            model.kind("damper.stateSelect")
    with FmuModel(vendor_fmus["MassSpringSystem"]) as model:
        with pytest.raises(BindingError, match="an input cannot be bound as 'fixed'"):
            resolve_bindings(model, ["k1"], {"k1": "fixed"})
