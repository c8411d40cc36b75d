"""Result files: written atomically, never overwriting a finished result unless asked.

Every result file (JSON, text, figures) is written through `atomic_target`: to a temporary
file in the target's folder, fsynced, then moved into place, so a reader sees either the old
file, or nothing, or the whole new file, even after a crash. Without `overwrite` the move is a
hard link, which fails if the target appeared in the meantime, so two writers cannot both
think they won. `refuse_existing` is the one check that a result is not in the way, made
before a long computation as well as at the write.

Figures are saved in each format of `figure_formats` (PNG by default; `fmubif --figures`).
"""
from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Sequence

import numpy as np

from .errors import ResultExistsError

if TYPE_CHECKING:
    from .fmi.fmu import FmuModel
    from .settle import SettleResult

FIGURE_FORMATS = ("png", "pdf", "svg")
# What every figure is saved as: PNG (for people) by default, cheap; PDF (for papers) or SVG
# on request (`fmubif --figures png,pdf ...`; `fmubif --figures pdf plot FOLDER` later).
figure_formats: tuple[str, ...] = ("png",)

def json_default(value: Any) -> Any:
    """json.dump's fallback for numpy values and paths."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def refuse_existing(*paths: Path | str, overwrite: bool = False, what: str = "a finished result",
                    hint: str = "pass overwrite=True (command line: --overwrite) to replace it"
                    ) -> None:
    """ResultExistsError naming the first of `paths` that exists, unless overwrite: checked
    before a long computation, so that its results are not lost to a folder already in use,
    and again by `atomic_target` at the write."""
    if overwrite:
        return
    for path in map(Path, paths):
        if path.exists():
            raise ResultExistsError(f"{path}: {what} is already there; {hint}")


@contextmanager
def atomic_target(path: Path | str, overwrite: bool = False) -> Iterator[Path]:
    """A temporary path beside `path` to write to (a hidden name ending in .tmp, which no
    reader takes for a result); when the block ends without error it is fsynced and moved onto
    `path`, otherwise removed. ResultExistsError if a finished result is at `path` and not
    overwrite."""
    path = Path(path)
    refuse_existing(path, overwrite=overwrite)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    make_ordinary(tmp)
    try:
        yield Path(tmp)
        _fsync_file(tmp)
        if overwrite:
            os.replace(tmp, path)
        else:
            _link_new(tmp, path)
    except BaseException:
        _unlink_quietly(tmp)
        raise
    _fsync_folder(path.parent)


def write_json_atomic(path: Path | str, obj: Any, overwrite: bool = False) -> Path:
    """Write obj as JSON to path atomically; ResultExistsError if path exists and not overwrite."""
    with atomic_target(path, overwrite) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(obj, fh, indent=2, default=json_default, allow_nan=False)
            fh.write("\n")
    return Path(path)


def write_text_atomic(path: Path | str, text: str, overwrite: bool = False) -> Path:
    """Write text (UTF-8) to path atomically; ResultExistsError if path exists and not overwrite."""
    with atomic_target(path, overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def set_figure_formats(formats: Sequence[str]) -> None:
    """The formats every figure of this process is saved in from now on; 'none' alone: no
    figures at all (a scripted run's; `fmubif plot` draws them later from the result files)."""
    global figure_formats
    if list(formats) == ["none"]:
        figure_formats = ()
        return
    unknown = sorted(set(formats) - set(FIGURE_FORMATS))
    if unknown or not formats:
        raise ValueError(f"figure formats {', '.join(unknown) or '(none)'}: choose from "
                         f"{', '.join(FIGURE_FORMATS)}, or none alone")
    figure_formats = tuple(dict.fromkeys(formats))


def figure_files(path: Path) -> list[Path]:
    """The files `save_figure` writes for `path`: one per format of `figure_formats`."""
    return [path.with_suffix(f".{fmt}") for fmt in figure_formats]


def save_figure(figure: Any, path: Path, overwrite: bool = False) -> list[Path]:
    """Save a matplotlib figure in each of `figure_formats`, atomically."""
    written = []
    for target in figure_files(path):
        with atomic_target(target, overwrite) as tmp:
            figure.savefig(tmp, format=target.suffix[1:], dpi=150, bbox_inches="tight")
        written.append(target)
    return written


def make_ordinary(path: str | Path) -> None:
    """mkstemp makes its file private (0600); a result is an ordinary file (0666 & ~umask)."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def _link_new(tmp: str, path: Path) -> None:
    """Move tmp to path only if path does not exist (hard link, else an exists check)."""
    try:
        os.link(tmp, path)
    except FileExistsError:
        refuse_existing(path)
    except OSError:  # a file system without hard links
        refuse_existing(path)
        os.replace(tmp, path)
        return
    os.unlink(tmp)


def _unlink_quietly(path: str) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def _fsync_file(path: str) -> None:
    """The file's data on disk before it takes the target's name."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_folder(folder: Path) -> None:
    """Make the rename itself durable (POSIX); a no-op where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def equilibrium_record(model: "FmuModel", result: "SettleResult",
                       parameters: dict[str, float]) -> dict[str, Any]:
    """The settle result as the `fmubif.equilibrium/1` JSON object."""
    return {
        "schema": "fmubif.equilibrium/1",
        "fmu": {"path": str(model.path), "guid": model.guid, "model_name": model.model_name},
        "parameters": {k: float(v) for k, v in parameters.items()},
        "state_names": list(result.state_names),
        "x": [float(v) for v in result.x],
        "residual": float(result.residual),
        "seconds": float(result.seconds),
        "calls": dict(result.calls),
        "settled": bool(result.settled),
        "t_settle": float(result.t_settle),
        "message": result.message,
    }
