"""Study files: a whole `fmubif study` for any FMU, as TOML (`fmubif study --config FILE`).

`write_config(plan, fmu)` writes a plan as a study file, one comment line per key (by hand:
tomllib only reads); `read_config(path)` reads one back into the FMU and its `StudyPlan`.
Every table and key is checked against the fields of `StudyPlan`, `VerifyOptions`,
`SettleOptions`, `IntegratorOptions` and `FamilyOptions`, every variable name against the FMU's model
description; a mistake raises `StudyFileError` naming the file, the key and the closest
valid names. A relative FMU path is relative to the study file's folder.
"""
from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path
from typing import Any, Mapping

from .cycles import FamilyOptions
from .errors import FmuError, StudyFileError, closest_names
from .fmi.archive import check_fmu
from .fmi.embedded import embedded_fmus
from .settle import SettleOptions
from .study import StudyPlan
from .study_cycles import CYCLES
from .verify import VerifyOptions

# One comment per key; the keys of the file are these (and the fields they describe).
TOP = {
    "fmu": "the FMU (.fmu file or extracted folder); a relative path is relative to this file",
    "model": "the name in the report's title",
    "parameter": "the primary (continuation) parameter, e.g. the speed; any variable of the FMU",
    "start": "first value of the primary parameter, settled there",
    "stop": "last value of the primary parameter",
    "across": "the sweep parameter, e.g. the load: one branch per value of it",
    "sweep": "[LO, HI, N]: N values of the sweep parameter from LO to HI",
    "grid": "[[LO, HI, N], [LO, HI, N]]: time-domain runs, primary x sweep parameter",
    "plot_state": "the state drawn against the primary parameter (\"norm\": the norm of x)",
    "hopf_curves": "continue the sweep's Hopf points as curves in (parameter, across): the "
                   "true stability boundary, through its nose",
    "cycles": "limit cycles born at the Hopf points of: \"branch\" (the one branch), \"all\" "
              "(every branch of the sweep too) or \"none\"",
    "boundary_runs": "time-domain runs either side of the Hopf curves, at this many levels of "
                     "across (0: none)",
    "boundary_margin": "how far either side of a curve those runs sit, relative to the "
                       "parameter's value there",
    "second_model": "another FMU with the same parameters (an embedded model's name or a path, "
                    "relative to this file) whose boundary is set beside this one",
}
VALUES = "fixed settings: NAME = VALUE for parameters or inputs of the FMU"
SECOND_VALUES = ("the second model's settings that differ from [values] (NAME = VALUE; "
                 "only with second_model)")
OPTIONS = {
    "verify": {
        "output": "the state or variable whose oscillation is classified (absent: the first state)",
        "t_end": "seconds simulated after the perturbation; inf: chosen from the linearisation "
                 "at each run's equilibrium and extended until decided ([verify.window])",
        "amplitude": "the perturbation, relative to each state's nominal value",
        "rate_tol": "|growth rate| (1/s) at or below which a run is 'm' (marginal)",
        "decades": "the rate is fitted while the envelope stays within this many decades",
        "samples": "output samples of each run",
        "interface": "the perturbed run's integrator: \"CoSimulation\" (the FMU's own), "
                     "\"ModelExchange\" (fmubif's) or \"auto\" (CS where the FMU can start it from a state)",
        "tolerance": "relative tolerance of a Co-Simulation run",
    },
    "settle": {
        "newton_first": "Newton from the start values first, a simulation only if it fails",
        "tol": "settled when max |f_i| / nominal_i < tol (1/s); Newton does the rest",
        "t_max": "longest touchdown simulation (s) before Newton; 0: Newton alone",
        "growth": "the simulation stops when max |f_i| / nominal_i grows this many times its smallest ...",
        "stall_steps": "... or does not fall 1 % below it in this many steps",
        "newton_tol": "Newton stops when max |f_i| / nominal_i < newton_tol ...",
        "newton_step_tol": "... or when its step is below this times every state's nominal",
        "max_newton": "most Newton iterations",
        "require_settled": "fail instead of polishing when the simulation does not settle",
    },
    "verify.window": {
        "periods": "an automatic window holds this many periods of the slowest mode the output sees ...",
        "e_folds": "... and this many e-folds of the leading mode's growth or decay",
        "sigmas": "decided when the fitted rate is this many standard errors from zero ...",
        "min_change": "... and the envelope changed by this much (log); else the run is doubled ...",
        "t_max": "... up to this window (s): a run still undecided there is 'm'",
    },
    "cycle_options": {
        "points": "point budget of each family of cycles",
        "ntst": "mesh intervals per orbit",
        "ncol": "collocation points per interval",
        "steps": "the largest arclength step is the parameter range / steps",
    },
    "settle.integrator": {
        "method": "stiff integrator: \"BDF\" or \"Radau\"",
        "rtol": "relative tolerance",
        "atol": "absolute tolerance, times each state's nominal value",
        "max_step": "longest step (s); inf: no limit",
        "max_steps": "most steps of one simulation",
    },
}
# [settle]: where each branch starts; [verify.settle]: where each run starts (the same keys).
OPTIONS["verify.settle"] = OPTIONS["settle"]
OPTIONS["verify.settle.integrator"] = OPTIONS["settle.integrator"]
# the heading comment of each table
HEADINGS = {"settle": "the equilibrium each branch starts from: Newton, else a simulation and Newton",
            "verify": "the time-domain runs",
            "verify.settle": "the equilibrium each run starts from (as [settle])",
            "cycle_options": "how each family of limit cycles is discretised and how far it goes"}


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "inf" if value == math.inf else "-inf" if value == -math.inf else repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(f"no TOML for {value!r}")


def _key(name: str) -> str:
    return name if name.replace("_", "").replace("-", "").isalnum() and name.isascii() else json.dumps(name)


def write_config(plan: StudyPlan, fmu: Path) -> str:
    """`plan` on `fmu` as a study file: what `read_config` reads back to the same plan."""
    lines = ["# fmubif study file: `fmubif study --config THIS_FILE` runs the study it describes.",
             ""]
    top = {**dataclasses.asdict(plan), "fmu": str(fmu)}
    for key, comment in TOP.items():
        lines += [f"# {comment}", f"# {key} = \"...\"" if top[key] is None
                  else f"{key} = {_toml(top[key])}"]
    for table, values, comment in (("values", plan.values, VALUES),
                                   ("second_values", plan.second_values, SECOND_VALUES)):
        lines += ["", f"# {comment}", f"[{table}]"]
        lines += [f"{_key(k)} = {_toml(float(v))}" for k, v in values.items()]
    tables = {"settle": plan.settle, "settle.integrator": plan.settle.integrator,
              "verify": plan.verify, "verify.window": plan.verify.window,
              "verify.settle": plan.verify.settle,
              "verify.settle.integrator": plan.verify.settle.integrator,
              "cycle_options": plan.cycle_options}
    for table, obj in tables.items():
        lines += [""] + ([f"# {HEADINGS[table]}"] if table in HEADINGS else []) + [f"[{table}]"]
        for key, comment in OPTIONS[table].items():
            value = getattr(obj, key)
            lines += [f"# {comment}", f"# {key} = \"...\"" if value is None
                      else f"{key} = {_toml(value)}"]
    return "\n".join(lines) + "\n"


# ---- reading --------------------------------------------------------------------------------

def _fail(path: Path, key: str, message: str) -> StudyFileError:
    return StudyFileError(path, f"key {key!r}: {message}")


def _unknown(path: Path, table: Mapping[str, Any], known, prefix: str) -> None:
    for key in table:
        if key not in known:
            hint = closest_names(key, known)
            did = f"; did you mean {', '.join(map(repr, hint))}?" if hint else \
                f"; valid keys: {', '.join(known)}"
            raise _fail(path, prefix + key, f"unknown key{did}")


def _number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(path, key, f"expected a number, got {value!r}")
    return float(value)


def _typed(path: Path, key: str, value: Any, default: Any) -> Any:
    """`value` checked against the type of the field's default (None: a string)."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise _fail(path, key, f"expected true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(path, key, f"expected an integer, got {value!r}")
        return value
    if isinstance(default, float):
        return _number(path, key, value)
    if not isinstance(value, str):
        raise _fail(path, key, f"expected a string, got {value!r}")
    return value


def _range(path: Path, key: str, value: Any) -> tuple[float, float, int]:
    if not isinstance(value, list) or len(value) != 3:
        raise _fail(path, key, f"expected [LO, HI, N], got {value!r}")
    lo, hi = _number(path, key, value[0]), _number(path, key, value[1])
    n = value[2]
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise _fail(path, key, f"N must be an integer of at least 1, got {n!r}")
    return lo, hi, n


def _options(path: Path, table: Any, obj: Any, name: str) -> Any:
    """The dataclass `obj` with the table's keys replaced (nested tables: nested options)."""
    if not isinstance(table, dict):
        raise _fail(path, name, "expected a table")
    fields = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    _unknown(path, table, list(fields), name + ".")
    changes = {}
    for key, value in table.items():
        default = fields[key]
        if dataclasses.is_dataclass(default):
            changes[key] = _options(path, value, default, f"{name}.{key}")
        else:
            changes[key] = _typed(path, f"{name}.{key}", value, default)
    try:
        return dataclasses.replace(obj, **changes)
    except (TypeError, ValueError) as exc:
        raise _fail(path, name, str(exc)) from None


def _choice(path: Path, key: str, value: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise _fail(path, key, f"expected one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def _check_fmu(path: Path, fmu: Path, key: str = "fmu"):
    if not fmu.exists():
        near = closest_names(fmu.name, [p.name for p in fmu.parent.glob("*.fmu")]) \
            if fmu.parent.is_dir() else []
        hint = f"; did you mean {', '.join(map(repr, near))} (in {fmu.parent})?" if near else ""
        raise _fail(path, key, f"{fmu}: no such file or folder{hint}")
    try:
        return check_fmu(fmu)
    except FmuError as exc:
        raise _fail(path, key, str(exc)) from None


def _relative_fmu(path: Path, value: str) -> Path:
    fmu = Path(value).expanduser()
    return fmu if fmu.is_absolute() else path.parent / fmu


def _check_names(path: Path, fmu: Path, md, checks) -> None:
    """Every (key, variable name) of `checks` a variable of the model description `md`."""
    names = [v.name for v in md.modelVariables]
    for key, name in checks:
        if name not in names:
            hint = closest_names(name, names)
            did = f"; did you mean {', '.join(map(repr, hint))}?" if hint else ""
            raise StudyFileError(path, f"key {key!r}: variable {name!r}: no such variable in "
                                 f"the model description of {fmu}{did}")


def _second(path: Path, doc: Mapping[str, Any]) -> tuple[Any, dict[str, float], Any, Any]:
    """second_model (an embedded model's name as it is, a path made absolute), its values,
    its FMU and model description (None without a second model)."""
    values = doc.get("second_values", {})
    if not isinstance(values, dict):
        raise _fail(path, "second_values", "expected a table of NAME = VALUE")
    values = {k: _number(path, f"second_values.{k}", v) for k, v in values.items()}
    model = doc.get("second_model")
    if model is None:
        return None, values, None, None
    if not isinstance(model, str):
        raise _fail(path, "second_model", f"expected a string, got {model!r}")
    embedded = embedded_fmus()
    fmu = embedded[model] if model in embedded else _relative_fmu(path, model)
    md = _check_fmu(path, fmu, "second_model")
    return (model if model in embedded else str(fmu)), values, fmu, md


def read_config(path: Path | str) -> tuple[Path, StudyPlan]:
    """The FMU and the plan of the study file at `path`; `StudyFileError` on any mistake."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StudyFileError(path, "no such study file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise StudyFileError(path, f"not a readable TOML file: {exc}") from None
    known = [*TOP, "values", "second_values", "settle", "verify", "cycle_options"]
    _unknown(path, doc, known, "")
    for key in ("fmu", "parameter", "start", "stop", "across", "sweep", "grid"):
        if key not in doc:
            raise _fail(path, key, f"missing (a study file needs {', '.join(known[:8])})")
    if not isinstance(doc.get("hopf_curves", True), bool):
        raise _fail(path, "hopf_curves", f"expected true or false, got {doc['hopf_curves']!r}")
    for key in ("fmu", "model", "parameter", "across", "plot_state", "cycles"):
        if key in doc and not isinstance(doc[key], str):
            raise _fail(path, key, f"expected a string, got {doc[key]!r}")
    fmu = _relative_fmu(path, doc["fmu"])
    md = _check_fmu(path, fmu)
    second_model, second_values, second_fmu, second_md = _second(path, doc)
    grid = doc["grid"]
    if not isinstance(grid, list) or len(grid) != 2:
        raise _fail(path, "grid", f"expected two ranges [[LO, HI, N], [LO, HI, N]], got {grid!r}")
    values = doc.get("values", {})
    if not isinstance(values, dict):
        raise _fail(path, "values", "expected a table of NAME = VALUE")
    try:
        plan = _plan(path, doc, fmu, values, grid, second_model, second_values)
    except StudyFileError:
        raise
    except ValueError as exc:  # the plan's own checks of its values
        raise StudyFileError(path, str(exc)) from None
    checks = [("parameter", plan.parameter), ("across", plan.across),
              *((f"values.{k}", k) for k in plan.values)]
    if plan.plot_state != "norm":
        checks.append(("plot_state", plan.plot_state))
    if plan.verify.output is not None:
        checks.append(("verify.output", plan.verify.output))
    _check_names(path, fmu, md, checks)
    if second_md is not None:
        _check_names(path, second_fmu, second_md,
                     [("parameter", plan.parameter), ("across", plan.across),
                      *((f"values.{k}", k) for k in plan.values if k not in second_values),
                      *((f"second_values.{k}", k) for k in second_values)])
    return fmu, plan


def _plan(path: Path, doc: Mapping[str, Any], fmu: Path, values: Mapping[str, Any], grid: list,
          second_model: Any, second_values: dict[str, float]) -> StudyPlan:
    """The StudyPlan of the study file's keys (ValueError from the plan's own checks)."""
    return StudyPlan(
        model=doc.get("model", fmu.stem), parameter=doc["parameter"],
        start=_number(path, "start", doc["start"]), stop=_number(path, "stop", doc["stop"]),
        across=doc["across"], sweep=_range(path, "sweep", doc["sweep"]),
        grid=(_range(path, "grid", grid[0]), _range(path, "grid", grid[1])),
        values={k: _number(path, f"values.{k}", v) for k, v in values.items()},
        plot_state=doc.get("plot_state", "norm"),
        settle=_options(path, doc.get("settle", {}), SettleOptions(), "settle"),
        verify=_options(path, doc.get("verify", {}), VerifyOptions(), "verify"),
        hopf_curves=doc.get("hopf_curves", StudyPlan.hopf_curves),
        cycles=_choice(path, "cycles", doc.get("cycles", StudyPlan.cycles), CYCLES),
        cycle_options=_options(path, doc.get("cycle_options", {}), FamilyOptions(),
                               "cycle_options"),
        boundary_runs=_typed(path, "boundary_runs", doc.get("boundary_runs", StudyPlan.boundary_runs),
                             StudyPlan.boundary_runs),
        boundary_margin=_number(path, "boundary_margin",
                                doc.get("boundary_margin", StudyPlan.boundary_margin)),
        second_model=second_model, second_values=second_values)
