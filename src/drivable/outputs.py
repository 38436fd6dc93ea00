"""Output folders that never touch the user's data, and batches that resume.

Every command that writes a folder opens it with :func:`open_output_dir`:

* the output may not be, contain or lie inside a folder (or file) the command
  reads: inputs are read-only;
* a folder that already holds files must carry the manifest
  ``drivable-run.json`` of the same command: files drivable did not write are
  never written over, whatever the flags;
* the manifest records the settings; a re-run with the same settings continues
  (a batch skips the frames whose outputs are complete), other settings are
  refused with the list of differences unless ``overwrite`` says to redo the
  folder with the new ones;
* temporaries of writes that a kill interrupted (``.NAME.*.tmp``, see
  :func:`~drivable.dataset.write_bytes`) are removed when a folder is re-opened.

Examples
--------
>>> import tempfile
>>> out = Path(tempfile.mkdtemp()) / "labels"
>>> open_output_dir(out, "label", {"mode": "default"}).resumed
False
>>> open_output_dir(out, "label", {"mode": "default"}).resumed
True
>>> open_output_dir(out, "label", {"mode": "paper"})
Traceback (most recent call last):
...
drivable.dataset.DatasetError: ...labels: was made with other settings (mode: 'default' -> 'paper'); ...
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from . import __version__
from .dataset import DatasetError, TEMPORARY_GLOB, jsonable, write_json

__all__ = ["MANIFEST", "OutputDir", "open_output_dir", "check_output_dir", "refuse_inputs", "read_manifest", "settings_differences"]

MANIFEST = "drivable-run.json"
MANIFEST_FORMAT = "drivable-output-1"


@dataclass(frozen=True)
class OutputDir:
    path: Path
    resumed: bool
    """True when the folder held this command's outputs with the same settings
    and ``overwrite`` was not given: complete outputs may be kept."""


def _resolved(p: str | Path) -> Path:
    return Path(p).expanduser().resolve()


def _nested(a: Path, b: Path) -> bool:
    return a == b or a.is_relative_to(b) or b.is_relative_to(a)


def refuse_inputs(out: str | Path, inputs: Iterable[str | Path | None]) -> None:
    """Raise :class:`DatasetError` when ``out`` is an input, lies inside an
    input folder, or would hold an input (a folder or a file).

    Examples
    --------
    >>> refuse_inputs("/data/run", ["/data/gmrpd"])
    >>> refuse_inputs("/data/gmrpd/out", ["/data/gmrpd"])
    Traceback (most recent call last):
    ...
    drivable.dataset.DatasetError: /data/gmrpd/out: the output would lie inside the input /data/gmrpd; inputs are read-only, choose an output outside it
    """
    o = _resolved(out)
    for given in inputs:
        if given is None:
            continue
        i = _resolved(given)
        if o == i:
            raise DatasetError(f"{out}: is also an input of this command; inputs are read-only, choose another output")
        if o.is_relative_to(i):
            raise DatasetError(f"{out}: the output would lie inside the input {given}; inputs are read-only, choose an output outside it")
        if i.is_relative_to(o):
            raise DatasetError(f"{out}: the output would contain the input {given}; inputs are read-only, choose another output")


def check_output_dir(out: str | Path, inputs: Iterable[str | Path | None] = ()) -> None:
    """What :func:`open_output_dir` refuses before it reads a manifest: an output
    that is a file, or one that is or holds an input, or lies inside one
    (:func:`refuse_inputs`).  Commands call it first, before any frame is read, so
    that a mistyped ``--out`` is named at once."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out}: exists and is not a folder; choose a folder for the outputs")
    refuse_inputs(out, inputs)


def read_manifest(folder: str | Path) -> dict | None:
    """A folder's manifest, or None when it has none (or an unreadable one)."""
    path = Path(folder) / MANIFEST
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("format") == MANIFEST_FORMAT else None


def _flatten(d: object, prefix: str = "") -> dict[str, object]:
    if isinstance(d, dict):
        out: dict[str, object] = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: d}


def settings_differences(old: dict, new: dict) -> list[str]:
    """``"key: old -> new"`` for every (nested) setting that differs.

    Examples
    --------
    >>> settings_differences({"a": 1, "b": {"c": 2}}, {"a": 1, "b": {"c": 3}})
    ['b.c: 2 -> 3']
    """
    a, b = _flatten(old), _flatten(new)
    return [f"{k}: {a.get(k)!r} -> {b.get(k)!r}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]


def _remove_temporaries(folder: Path) -> int:
    n = 0
    for tmp in folder.rglob(TEMPORARY_GLOB):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)
            n += 1
    return n


def open_output_dir(
    out: str | Path, command: str, settings: dict, inputs: Iterable[str | Path | None] = (), overwrite: bool = False
) -> OutputDir:
    """Check and create the output folder of ``drivable COMMAND`` and record its
    manifest (see the module's docstring); a clear :class:`DatasetError` for a
    folder that cannot be used."""
    out = Path(out)
    check_output_dir(out, inputs)
    settings = jsonable(settings)
    manifest = read_manifest(out) if out.is_dir() else None
    resumed = False
    if out.is_dir() and any(out.iterdir()):
        if manifest is None:
            if (out / "camera.json").is_file() and "drivable-camera" in (out / "camera.json").read_text(errors="replace"):
                raise DatasetError(f"{out}: holds outputs of an older drivable, without the manifest {MANIFEST} that says "
                                   "with which settings; choose a new or empty folder")
            example = next(iter(sorted(p.name for p in out.iterdir())))
            raise DatasetError(f"{out}: holds files that drivable did not write (e.g. {example}); choose a new or empty folder")
        if manifest.get("command") != command:
            raise DatasetError(f"{out}: holds the outputs of 'drivable {manifest.get('command')}', not of 'drivable {command}'; choose another folder")
        diffs = settings_differences(manifest.get("settings", {}), settings)
        if diffs and not overwrite:
            shown = "; ".join(diffs[:4]) + (f"; and {len(diffs) - 4} more" if len(diffs) > 4 else "")
            raise DatasetError(
                f"{out}: was made with other settings ({shown}); re-run with the same settings to continue it, "
                "--overwrite to redo it with these, or choose another folder"
            )
        resumed = not overwrite
        _remove_temporaries(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / MANIFEST, {"format": MANIFEST_FORMAT, "command": command, "drivable": __version__, "settings": settings})
    except PermissionError:
        raise DatasetError(f"{out}: not writable (permission denied)") from None
    return OutputDir(out, resumed)
