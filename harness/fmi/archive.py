"""Checking an FMU file before use, and extracting it into a temporary folder.

All checks run on the archive itself, so that a refused FMU leaves nothing behind:
the file exists, is a zip whose members all stay inside the extraction folder (no two with
one name, not more than MAX_UNPACKED_BYTES unpacked), carries a model description that says
FMI 2.0 with a <ModelExchange> element and holds what the harness relies on (unique names,
numbers that are numbers, every state derivative tied to its state), and a binary for this
platform. A model description that fails fmpy's strict validation (XML schema, variable
naming convention, model structure) is loaded anyway with a warning: vendor FMUs often
break a rule that does not matter to an importer. That validation's verdict is kept on disk
(`validation_cache`), by the description's content, for the next command on the same FMU.
"""
from __future__ import annotations

import copy
import functools
import hashlib
import os
import re
import shutil
import tempfile
import warnings
import zipfile
import zlib
from pathlib import Path, PurePosixPath

import fmpy
from fmpy.model_description import ModelDescription, ValidationError, read_model_description

from ..errors import (FmuFileNotFoundError, FmuValidationWarning, ModelDescriptionError,
                      NoBinaryError, NotAnFmuError, NotModelExchangeError, UnsafeArchiveError,
                      UnsupportedFmiVersionError)

MODEL_DESCRIPTION = "modelDescription.xml"
# Refuse zip bombs before extracting: the largest FMUs we know of (multibody models with
# flexible bodies, many-state Modelica exports) unpack to a few hundred MB.
MAX_UNPACKED_BYTES = 4 * 2**30
# The binary's path is built from the model identifier: a C identifier, as FMI requires.
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_VALIDATION_WARNINGS: dict = {}  # the warnings registry of `_warn`
CACHE_ENV = "FMUBIF_CACHE"  # the validation cache's folder, or "off"


def check_fmu(path: Path | str) -> ModelDescription:
    """Check `path` (an .fmu or an extracted folder) and return its model description.

    Raises the specific `FmuError` subclass of the first problem found. A file already
    checked in this process, unchanged since (same inode, size and times), is not read and
    validated again (a command checks its FMU from several places: the gear with 10 modes
    takes 2.4 s, a copy of the cached description 0.04 s); its validation warning is issued
    again, and shown once.
    """
    path = Path(path)
    key = _key(path)
    md, problem = _ADOPTED.get(key) or _checked(*key)
    if problem:
        _warn(path, f"{path}: {problem}")
    return copy.deepcopy(md)  # the caller's own: the cached one stays as the file says


CheckRecord = tuple[tuple[Path, tuple[int, ...]], tuple[ModelDescription, str]]
# Checks made by another process (the parent of an isolation worker), adopted as this
# process's own: the same file, unchanged, need not be read and validated twice.
_ADOPTED: dict[tuple[Path, tuple[int, ...]], tuple[ModelDescription, str]] = {}


def _key(path: Path) -> tuple[Path, tuple[int, ...]]:
    """The file's resolved path and its version (inode, size and times)."""
    if not path.exists():
        raise FmuFileNotFoundError(path, "no such file or folder")
    described = path / MODEL_DESCRIPTION if path.is_dir() else path
    stat = described.stat()
    return path.resolve(), (stat.st_ino, stat.st_size, stat.st_mtime_ns, stat.st_ctime_ns)


def check_record(path: Path | str) -> CheckRecord:
    """What `check_fmu(path)` found, for another process to `adopt` (picklable)."""
    key = _key(Path(path))
    return key, _ADOPTED.get(key) or _checked(*key)


def adopt(record: CheckRecord) -> None:
    """Take another process's check of a file: `check_fmu` returns it while the file is
    unchanged (a changed file has another version and is checked again)."""
    key, result = record
    _ADOPTED[key] = result


@functools.lru_cache(maxsize=64)
def _checked(path: Path, version: tuple[int, ...]) -> tuple[ModelDescription, str]:
    """The model description of the FMU at `path` as of `version` (its inode, size and
    times), and what fmpy's strict validation says of it ('' if nothing); raises on the
    first problem."""
    members = _members(path)
    md = _read(path)
    if md.fmiVersion != "2.0":
        hint = "an FMI 3.0 importer" if md.fmiVersion.startswith("3") else "an export as FMI 2.0"
        raise UnsupportedFmiVersionError(
            path, f"FMI {md.fmiVersion} FMU; fmubif supports FMI 2.0 only (use {hint})")
    if md.modelExchange is None:
        raise NotModelExchangeError(
            path, "Co-Simulation-only FMU: fmubif needs the <ModelExchange> interface "
            "(export the model as FMI 2.0 Model Exchange)")
    _check_structure(path, md)
    binary = f"binaries/{fmpy.platform}/{md.modelExchange.modelIdentifier}{fmpy.sharedLibraryExtension}"
    if binary not in members:
        platforms = sorted({m.split("/")[1] for m in members
                            if m.startswith("binaries/") and m.count("/") >= 2 and m.split("/")[1]})
        raise NoBinaryError(
            path, f"no binary for this platform: {binary} is missing "
            f"(platforms present: {', '.join(platforms) or 'none'})")
    return md, _validation_problem(path)


def extract(path: Path | str) -> Path:
    """Extract a checked .fmu into a new temporary folder (the caller removes it).

    A member that cannot be read (corrupt data, a bad CRC, a full disk) leaves no folder."""
    folder = Path(tempfile.mkdtemp(prefix="fmubif-"))
    try:
        with zipfile.ZipFile(path) as zf:
            zf.extractall(folder)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError) as exc:
        shutil.rmtree(folder, ignore_errors=True)
        raise NotAnFmuError(path, f"corrupt archive, cannot extract it: {exc}") from exc
    return folder


def _members(path: Path) -> set[str]:
    """Names of the files of the FMU, refusing archives that would escape their folder."""
    if path.is_dir():
        if not (path / MODEL_DESCRIPTION).is_file():
            raise NotAnFmuError(path, f"folder without {MODEL_DESCRIPTION}")
        return {p.relative_to(path).as_posix() for p in path.rglob("*") if p.is_file()}
    if not zipfile.is_zipfile(path):
        raise NotAnFmuError(path, "not a zip archive (an .fmu is a zip file)")
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise NotAnFmuError(path, f"corrupt zip archive: {exc}") from exc
    names = [info.filename for info in infos]
    for name in names:
        pure = PurePosixPath(name.replace("\\", "/"))
        # zipfile silently drops '..' and leading '/' on extraction; refuse instead,
        # since such an archive is malformed or malicious.
        if pure.is_absolute() or ".." in pure.parts or ":" in name or "\\" in name:
            raise UnsafeArchiveError(
                path, f"zip member {name!r} would be extracted outside the extraction folder")
    seen: set[str] = set()
    for name in names:
        key = name.rstrip("/")
        if key in seen:  # which one would be read, and which extracted, is up to the tool
            raise UnsafeArchiveError(path, f"two zip members are named {name!r}")
        seen.add(key)
    unpacked = sum(info.file_size for info in infos)
    if unpacked > MAX_UNPACKED_BYTES:
        raise UnsafeArchiveError(path, f"the archive would unpack to {unpacked} bytes, more than "
                                 f"the limit of {MAX_UNPACKED_BYTES} "
                                 "(harness.fmi.archive.MAX_UNPACKED_BYTES)")
    if MODEL_DESCRIPTION not in names:
        raise NotAnFmuError(path, f"zip archive without {MODEL_DESCRIPTION}")
    return set(names)


def _read(path: Path) -> ModelDescription:
    try:
        return read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises bare Exception for unknown versions, lxml for bad XML
        if "Unsupported FMI version" in str(exc):
            raise UnsupportedFmiVersionError(path, f"{exc}; fmubif supports FMI 2.0 only") from exc
        raise ModelDescriptionError(path, f"unreadable {MODEL_DESCRIPTION}: {exc}") from exc


def _check_structure(path: Path, md: ModelDescription) -> None:
    """What the harness relies on and fmpy's lenient reading does not check."""
    def bad(message: str, variable: str | None = None) -> ModelDescriptionError:
        return ModelDescriptionError(path, f"{message} (in {MODEL_DESCRIPTION})", variable=variable)

    if not md.guid:
        raise bad("no guid attribute")
    identifier = md.modelExchange.modelIdentifier or ""
    if not _IDENTIFIER.match(identifier):
        raise bad(f"modelIdentifier {identifier!r} is not a C identifier (it names the binary)")
    experiment = md.defaultExperiment
    for attribute in ("startTime", "stopTime", "tolerance", "stepSize"):
        text = getattr(experiment, attribute, None) if experiment is not None else None
        if text is not None and not _is_real(text):
            raise bad(f"<DefaultExperiment {attribute}={text!r}> is not a real number")
    if any(not category.name for category in md.logCategories):
        raise bad("a log category without a name")
    names: set[str] = set()
    for var in md.modelVariables:
        if not var.name:
            raise bad(f"a variable without a name (valueReference {var.valueReference})")
        if var.name in names:
            raise bad("two variables have this name", variable=var.name)
        names.add(var.name)
        if var.type == "Real":
            for attribute in ("start", "nominal", "min", "max"):
                text = getattr(var, attribute)
                if text is not None and not _is_real(text):
                    raise bad(f"{attribute}={text!r} is not a real number", variable=var.name)
    for unknown in md.derivatives:
        var = unknown.variable
        state = var.derivative
        if var.type != "Real" or not hasattr(state, "valueReference"):
            raise bad("listed in <Derivatives> but not the derivative of a state (a Real variable "
                      "with a derivative attribute naming it)", variable=var.name)
        if state.type != "Real":
            raise bad(f"the state of this derivative, {state.name!r}, is not a Real variable",
                      variable=var.name)


def _is_real(text: str) -> bool:
    try:
        float(text)
    except (TypeError, ValueError):
        return False
    return True


def _validation_problem(path: Path) -> str:
    """What fmpy's strict validation finds wrong with the model description, '' if nothing;
    kept in the validation cache, as it depends on nothing but the description's text and
    fmpy's version (the gear's takes about a second, a 3-state FMU's a tenth, with the
    grammar library fmpy loads for it: more than some commands' numbers)."""
    cached = _cache_file(path)
    if cached is not None:
        try:
            return cached.read_text(encoding="utf-8")
        except OSError:  # not there yet (or unreadable): validate
            pass
    problem = _strict_validation(path)
    if cached is not None:
        _store(cached, problem)
    return problem


def _strict_validation(path: Path) -> str:
    try:
        read_model_description(str(path), validate=True, validate_variable_names=True,
                               validate_model_structure=True)
    except ValidationError as exc:
        problems = "; ".join(p.splitlines()[0] for p in exc.problems if p.strip())
        return f"the model description fails fmpy's strict validation, loading it anyway: {problems}"
    except Exception as exc:  # fmpy's strict checks can trip over what its lenient reading took
        return f"fmpy's strict validation of the model description failed ({exc}); loading it anyway"
    return ""


def validation_cache() -> Path | None:
    """The folder of the validation cache: $FMUBIF_CACHE, else fmubif/ in $XDG_CACHE_HOME or
    ~/.cache; None when FMUBIF_CACHE is 'off'."""
    given = os.environ.get(CACHE_ENV)
    if given == "off":
        return None
    if given:
        return Path(given)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "fmubif"


def _cache_file(path: Path) -> Path | None:
    """Where the verdict on this description's text under this fmpy is kept."""
    folder = validation_cache()
    if folder is None:
        return None
    if path.is_dir():
        text = (path / MODEL_DESCRIPTION).read_bytes()
    else:
        with zipfile.ZipFile(path) as zf:
            text = zf.read(MODEL_DESCRIPTION)
    digest = hashlib.sha256(f"fmpy {fmpy.__version__}\n".encode() + text).hexdigest()
    return folder / "validation" / f"{digest}.txt"


def _store(file: Path, problem: str) -> None:
    """Keep a verdict (written whole, then moved into place, for concurrent commands); a
    cache that cannot be written only costs the next command the validation."""
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=file.parent, suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(problem)
        os.replace(tmp, file)
    except OSError:
        pass


def _warn(path: Path, message: str) -> None:
    # Placed at the FMU file, not at the caller: a command checks a file several times, from
    # several places, and Python's default filter shows a warning once per place.
    warnings.warn_explicit(FmuValidationWarning(message), FmuValidationWarning, str(path), 0,
                           module=__name__, registry=_VALIDATION_WARNINGS)
