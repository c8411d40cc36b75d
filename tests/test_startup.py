"""Start-up: a command imports what it needs when it needs it (issue 16). `fmubif --help` and
`fmubif info` never load scipy's integrators, signal processing or optimisers, matplotlib or
dask, which cost 1-2 s of a small FMU's command; figures are PNG unless asked for more."""
import json
import subprocess
import sys

import pytest

from harness.cli import main

HEAVY = ("scipy.signal", "scipy.integrate", "scipy.optimize", "scipy.stats", "matplotlib",
         "dask", "distributed")
PROBE = """
import contextlib, io, sys
from harness.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    try:
        main({argv!r})
    except SystemExit:
        pass
print(sorted({{m for m in sys.modules if m.startswith({heavy!r})}}))
"""


@pytest.mark.parametrize("argv", [["--help"], ["info", "{fmu}"], ["continue", "--help"]])
def test_help_and_info_import_no_heavy_library(argv, trailing_wheel_fmu):
    argv = [a.format(fmu=trailing_wheel_fmu) for a in argv]
    done = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv, heavy=HEAVY)],
                          capture_output=True, text=True, check=True)
    assert done.stdout.strip().splitlines()[-1] == "[]", done.stdout


def test_figures_are_png_unless_asked(oscillator_fmu, tmp_path):
    args = ["continue", str(oscillator_fmu), "--param", "c", "--start", "0.5", "--stop", "0.1"]
    assert main(["-q", *args, "--out", str(tmp_path / "a")]) == 0
    assert sorted(p.suffix for p in (tmp_path / "a").glob("branch.*")) == [".json", ".png"]
    assert main(["-q", "--figures", "png,svg", *args, "--out", str(tmp_path / "b")]) == 0
    assert sorted(p.suffix for p in (tmp_path / "b").glob("branch.*")) == [".json", ".png", ".svg"]
    with pytest.raises(SystemExit) as info:
        main(["--figures", "gif", *args, "--out", str(tmp_path / "c")])
    assert info.value.code == 2 and not (tmp_path / "c").exists()


def test_each_command_is_listed_with_the_module_that_defines_it():
    """program.COMMAND_MODULES (which lets a command import its own module alone) against the
    modules' COMMANDS, in the order of `fmubif --help`."""
    import importlib

    from harness.cli import program

    found = {command.name: module for module in dict.fromkeys(program.COMMAND_MODULES.values())
             for command in importlib.import_module(f"harness.cli.{module}").COMMANDS}
    assert list(found.items()) == list(program.COMMAND_MODULES.items())
    assert [c.name for c in program.commands()] == list(program.COMMAND_MODULES)
    assert [c.name for c in program.commands("sweep")] == ["sweep"]


def test_a_branch_through_a_hopf_point_loads_no_optimiser_and_no_plotting(oscillator_fmu,
                                                                         tmp_path):
    """`continue` through the Oscillator's Hopf point at c = 0, in process: the Hopf point is
    located without scipy.optimize, and the figure is drawn by the plotting process."""
    out = tmp_path / "b"
    argv = ["-q", "continue", str(oscillator_fmu), "--param", "c", "--start", "0.5",
            "--stop", "-0.5", "--no-isolate", "--out", str(out)]
    done = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv, heavy=HEAVY)],
                          capture_output=True, text=True, check=True)
    assert done.stdout.strip().splitlines()[-1] == "[]", done.stdout
    doc = json.loads((out / "branch.json").read_text())
    hopf = [pt for pt in doc["special"] if pt["label"] == "HB"]
    assert len(hopf) == 1 and abs(hopf[0]["p"]) < 1e-8  # the closed form: c = 0
    assert (out / "branch.png").stat().st_size > 0


def test_no_figures_draws_nothing_and_loads_no_plotting(oscillator_fmu, tmp_path):
    """`--figures none` (a scripted run's): the documents only, no plotting process, no
    matplotlib; `fmubif plot` draws the figure later from them."""
    out = tmp_path / "b"
    argv = ["-q", "--figures", "none", "continue", str(oscillator_fmu), "--param", "c",
            "--start", "0.5", "--stop", "0.1", "--no-isolate", "--out", str(out)]
    probe = PROBE.format(argv=argv, heavy=HEAVY) + (
        "from harness import figure_process\n"
        "print(len(figure_process._PRESTARTED))\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip().splitlines()[-2:] == ["[]", "0"], done.stdout
    assert sorted(p.name for p in out.iterdir()) == ["branch.json", "timing.json"]
    assert main(["-q", "plot", str(out)]) == 0
    assert (out / "branch.png").stat().st_size > 0
