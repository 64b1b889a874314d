"""The output folder of a run: never a mix of two runs.

Every run that writes into ``--out`` lists the files it created in ``outputs.json`` there (written once before
the run with the files it plans, rewritten at the end with the files it made, so a killed run is cleaned up
too). The next run into that folder first removes exactly those files (and the folders they leave empty),
nothing else. A non-empty folder without that manifest is refused with one line (it may hold someone else's
files) unless ``overwrite``: then only the files of slopeland's own layout (:data:`LAYOUT`) are removed.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

from slopeland.errors import ConfigError
from slopeland.verification.outdir import LOCK_NAME, prepare_folder
from slopeland.verification.reports.results_json import ARTEFACTS

__all__ = ["LAYOUT", "MANIFEST_NAME", "prepare_output_folder", "write_manifest"]

MANIFEST_NAME = "outputs.json"
"""The manifest of a run's output folder: ``{"format": ..., "files": [relative paths]}``."""
MANIFEST_FORMAT = "slopeland-outputs/1"
LAYOUT = ("junit.xml", "results.json", "report.html", "compare.json", "compare.html", "plots/*.png",
          *(pattern.format("*") for pattern in ARTEFACTS.values()))  # fmt: skip
"""Files of a verify output folder, as glob patterns: what ``overwrite`` removes from a folder without manifest."""


def prepare_output_folder(out: str | Path, *, overwrite: bool = False) -> Path:
    """Make ``out`` ready for a new run: remove the previous run's files, or refuse a foreign folder.

    Raises :class:`ConfigError` (exit 2) for a non-empty folder without manifest unless ``overwrite``, and for a
    path that is not a folder or cannot be made one (:func:`~slopeland.verification.outdir.prepare_folder`).
    """
    out = prepare_folder(out)
    manifest = out / MANIFEST_NAME
    if manifest.is_file():
        _remove(out, _listed(manifest))
        manifest.unlink()
    elif any(p.name != LOCK_NAME for p in out.iterdir()):  # the run's own lock is not content
        if not overwrite:
            raise ConfigError(
                f"--out {out}: folder is not empty and holds no {MANIFEST_NAME} of an earlier slopeland run; "
                "choose an empty folder or pass --overwrite"
            )
        _remove(out, [p.relative_to(out).as_posix() for pattern in LAYOUT for p in out.glob(pattern)])
    return out


def write_manifest(out: str | Path, files: Iterable[str | Path]) -> Path:
    """List ``files`` (paths inside ``out``, absolute or relative to it; a run's planned files need not exist yet;
    paths outside ``out`` are left out) in ``out/outputs.json``."""
    out = Path(out).resolve()
    listed = sorted({_inside(out, Path(f)) for f in files} - {None, MANIFEST_NAME})
    path = out / MANIFEST_NAME
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"format": MANIFEST_FORMAT, "files": listed}, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def _inside(out: Path, file: Path) -> str | None:
    """``file`` relative to ``out`` (None when it lies outside it)."""
    path = file if file.is_absolute() else out / file
    try:
        return path.resolve().relative_to(out).as_posix()
    except ValueError:
        return None


def _listed(manifest: Path) -> list[str]:
    try:
        doc = json.loads(manifest.read_text(encoding="utf-8"))
        files = doc["files"]
        if doc.get("format") != MANIFEST_FORMAT or not all(isinstance(f, str) for f in files):
            raise ValueError("unknown format")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(
            f"{manifest}: not a slopeland output manifest ({exc}); remove it or choose another --out"
        ) from None
    return files


def _remove(out: Path, relative: Iterable[str]) -> None:
    """Delete the files (never outside ``out``), then the folders among their parents that are left empty."""
    root = out.resolve()
    parents: set[Path] = set()
    for name in relative:
        path = (root / name).resolve()
        if root not in path.parents or not path.is_file():
            continue
        path.unlink()
        parents.update(p for p in path.parents if root in p.parents)
    for folder in sorted(parents, key=lambda p: len(p.parts), reverse=True):
        if folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()
