"""Resumable result folders: a manifest of the requested work, and the finished pieces.

A sweep, verify or study folder holds `manifest.json` with the settings that determine its
results (not the number of workers, which changes none). `--resume` continues only a folder
made with the same settings, and says which setting differs otherwise; a folder that has a
manifest is not started again from scratch unless `--overwrite`.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

from .results import refuse_existing, write_json_atomic

MANIFEST_SCHEMA = "fmubif.manifest/1"
MANIFEST = "manifest.json"


class ResumeError(ValueError):
    """The folder cannot be resumed: no manifest, another command, or other settings."""


def plain(value: Any) -> Any:
    """Settings as JSON reads them back, for comparing: tuples as lists, paths as strings,
    and infinities (an unbounded integrator step) as the string "Infinity"."""
    return json.loads(json.dumps(value, default=str), parse_constant=str)


def prepare_folder(out: Path, command: str, settings: Mapping[str, Any], resume: bool,
                   overwrite: bool) -> None:
    """Check (resume) or write (fresh start) out/manifest.json for `command` with `settings`."""
    path = out / MANIFEST
    wanted = {"schema": MANIFEST_SCHEMA, "command": command, "settings": plain(dict(settings))}
    if resume:
        if not path.exists():
            raise ResumeError(f"{path}: no manifest, so nothing to resume; run without --resume")
        have = json.loads(path.read_text(encoding="utf-8"))
        if have.get("command") != command:
            raise ResumeError(f"{path}: made by `fmubif {have.get('command')}`, "
                              f"not `fmubif {command}`")
        differing = [k for k in sorted(set(have["settings"]) | set(wanted["settings"]))
                     if have["settings"].get(k) != wanted["settings"].get(k)]
        if differing:
            k = differing[0]
            raise ResumeError(f"{path}: made with other settings: {k} was "
                              f"{have['settings'].get(k)!r}, now {wanted['settings'].get(k)!r}"
                              + (f" (and {', '.join(differing[1:])})" if differing[1:] else "")
                              + "; use another --out, or --overwrite to start again")
        return
    refuse_existing(path, overwrite=overwrite, what="the manifest of earlier work",
                    hint="pass --resume to finish it or --overwrite to start again")
    write_json_atomic(path, wanted, overwrite=True)


def load_finished(path: Path) -> Any:
    """A finished piece written by an earlier run, or None; a damaged one is an error, since
    atomic writes never leave half a file."""
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ResumeError(f"{path}: not readable JSON ({exc}); remove it to recompute it") from None
