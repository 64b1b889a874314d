"""What slopeland wrote into an output folder, and nothing else it may touch: ``outputs.json``.

Every command that writes into a folder (``verify``, ``campaign`` with its ``report/``, ``falsify``, ``run
--out``, ``compare --out``, ``paper``) keeps one manifest there, :data:`MANIFEST_NAME`::

    {"format": "slopeland-outputs/2", "written": [...], "planned": [...], "foreign": [...]}

- ``written``: the files this tool wrote (recorded after writing them);
- ``planned``: the files the current (or a killed) run is going to write, each listed only when no file stood
  at its path when it was planned (the folder being locked by that run, a file found there later is its own);
- ``foreign``: files of someone else the run found in the folder and left in place (``verify --overwrite``).

A file is slopeland's own when it is ``written``, or ``planned`` and there (a regular file, never a link).
Only those are ever deleted (``verify`` removes the previous run's files first, so no folder mixes two runs;
a campaign its previous ``report/``). A run refuses, before anything flies, a folder holding a file of someone
else where it is going to write one (exit 2, listing them), unless ``overwrite``: then it replaces exactly
those files and says so, and leaves every other file alone. ``verify`` also refuses a folder that holds
files but no manifest unless ``overwrite`` (it may be someone's folder). A manifest of the first format
(``slopeland-outputs/1``, which mixed the plan with what was written) is read as a plan of unknown state:
nothing it lists is deleted.
"""

from __future__ import annotations

import contextlib
import os
import stat
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from slopeland.errors import ConfigError

from ..outdir import LOCK_NAME, owned_folder, write_text

__all__ = ["MANIFEST_FORMAT", "MANIFEST_NAME", "OutputFolder", "owned_output", "shown"]

MANIFEST_NAME = "outputs.json"
MANIFEST_FORMAT = "slopeland-outputs/2"
_OLD_FORMAT = "slopeland-outputs/1"
_SHOWN = 8
"""File names shown in a message (the rest are counted)."""


def shown(names: list[str]) -> str:
    """The first names of a list (and how many more), for one line."""
    more = f" and {len(names) - _SHOWN} more" if len(names) > _SHOWN else ""
    return ", ".join(names[:_SHOWN]) + more


def _strings(doc: dict, key: str, manifest: Path) -> set[str]:
    value = doc.get(key, [])
    if not isinstance(value, list) or not all(isinstance(f, str) for f in value):
        raise ConfigError(f"{manifest}: {key}: must be a list of file names; remove it or choose another --out")
    return set(value)


def _read(manifest: Path) -> tuple[set[str], set[str]]:
    """(written, planned) of a manifest; ConfigError for anything that is not one."""
    from ..validation import read_json

    doc = read_json(manifest, kind="output manifest")
    fmt = doc.get("format") if isinstance(doc, dict) else None
    if fmt == _OLD_FORMAT:
        _strings(doc, "files", manifest)
        return set(), set()  # a plan of unknown state: nothing in it is known to be ours
    if fmt != MANIFEST_FORMAT:
        raise ConfigError(f"{manifest}: not a slopeland output manifest (format {fmt!r}); remove it or choose "
                          "another --out")  # fmt: skip
    return _strings(doc, "written", manifest), _strings(doc, "planned", manifest)


@dataclass
class OutputFolder:
    """An output folder (resolved, locked by the caller) and what slopeland wrote there.

    ``overwrite``: replace files of someone else where this run writes (else they are refused).
    """

    root: Path
    overwrite: bool = False
    flag: str = "--out"
    written: set[str] = field(default_factory=set)
    planned: set[str] = field(default_factory=set)
    foreign: list[str] = field(default_factory=list)
    """Files of someone else found in the folder, left in place (listed by :meth:`claim` with ``survey``)."""
    replaced: list[str] = field(default_factory=list)
    """Files of someone else this run replaces (``overwrite``)."""
    had_manifest: bool = False

    @classmethod
    def open(cls, root: str | Path, *, overwrite: bool = False, flag: str = "--out") -> OutputFolder:
        """Read the folder's manifest (none: nothing in it is slopeland's)."""
        root = Path(root)
        folder = cls(root, overwrite, flag)
        manifest = root / MANIFEST_NAME
        if os.path.lexists(manifest):
            written, planned = _read(manifest)
            folder.written = {n for n in written | planned if folder._is_file(n)}  # a planned file there: ours
            folder.had_manifest = True
        return folder

    def relative(self, path: str | Path) -> str | None:
        """``path`` (absolute, or relative to the folder) as the folder-relative name; None outside the folder."""
        path = Path(path)
        full = Path(os.path.normpath(path if path.is_absolute() else self.root / path))
        try:
            return full.relative_to(self.root).as_posix()
        except ValueError:
            return None

    def _is_file(self, name: str) -> bool:
        try:
            return stat.S_ISREG(os.lstat(self.root / name).st_mode)
        except OSError:
            return False

    def ours(self, name: str) -> bool:
        """True for a regular file slopeland wrote (a file a killed run planned counts, see the module doc)."""
        return name in self.written and self._is_file(name)

    def adopt(self, names: Iterable[str]) -> None:
        """Count ``names`` as slopeland's (a store whose own manifest says so)."""
        self.written |= {n for n in names if self._is_file(n)}

    def clear(self, prefix: str = "") -> None:
        """Delete slopeland's files (those under ``prefix``, a folder-relative ``"report/"``; all by default) and
        the folders they leave empty; nothing else."""
        mine = sorted(n for n in self.written if n.startswith(prefix) and self.ours(n))
        parents: set[Path] = set()
        for name in mine:
            path = self.root / name
            if os.path.realpath(path.parent) != str(path.parent):  # under a link: not a file of this folder
                continue
            path.unlink()
            parents.update(p for p in path.parents if self.root in p.parents)
        for folder in sorted(parents, key=lambda p: len(p.parts), reverse=True):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only when empty
        self.written = {n for n in self.written if not n.startswith(prefix)}

    def claim(self, files: Iterable[str | Path], *, survey: bool = False) -> None:
        """Plan ``files`` (paths in the folder) before anything is written: refuse a file of someone else among
        them unless ``overwrite`` (a link where a folder should be always), and save the plan.

        ``survey``: also refuse a folder that holds files but no manifest unless ``overwrite``, and list every
        file of someone else (:attr:`foreign`).
        """
        names = sorted({n for n in map(self.relative, files) if n is not None} - {MANIFEST_NAME, LOCK_NAME})
        for name in names:
            self._check_folders(name)
        taken = [n for n in names if os.path.lexists(self.root / n) and not self.ours(n)]
        if survey:
            self.foreign = self._survey()
            if self.foreign and not self.had_manifest and not self.overwrite:
                raise ConfigError(
                    f"{self.flag} {self.root}: folder is not empty and holds no {MANIFEST_NAME} of an earlier "
                    f"slopeland run ({shown(self.foreign)}); choose an empty folder or pass --overwrite (files of "
                    "others are left in place)"
                )
        if taken and not self.overwrite:
            raise ConfigError(f"{self.flag} {self.root}: holds {len(taken)} file(s) slopeland did not write where this "
                              f"run writes: {shown(taken)}; move them, choose another {self.flag} or pass --overwrite "
                              "to replace exactly these")  # fmt: skip
        self.replaced = taken
        self.planned |= {n for n in names if not os.path.lexists(self.root / n)}
        self.save()
        if taken:
            print(f"note: --overwrite: replacing {len(taken)} file(s) slopeland did not write: {shown(taken)}",
                  file=sys.stderr)  # fmt: skip

    def _check_folders(self, name: str) -> None:
        """Refuse a folder on the way to ``name`` that is a link (nothing is written through one)."""
        folder = self.root
        for part in Path(name).parts[:-1]:
            folder = folder / part
            if folder.is_symlink():
                raise ConfigError(f"{folder}: is a symbolic link; slopeland does not write through links: remove "
                                  f"it or choose another {self.flag}")  # fmt: skip

    def _survey(self) -> list[str]:
        """Every file in the folder that is not slopeland's (links listed, never followed)."""
        found = []
        for top, dirs, files in os.walk(self.root):
            for name in files + [d for d in dirs if os.path.islink(os.path.join(top, d))]:
                rel = Path(top, name).relative_to(self.root).as_posix()
                if rel not in (MANIFEST_NAME, LOCK_NAME) and not self.ours(rel):
                    found.append(rel)
        return sorted(found)

    def record(self, files: Iterable[str | Path]) -> None:
        """``files`` were written: they are slopeland's; save the manifest."""
        names = {n for n in map(self.relative, files) if n is not None} - {MANIFEST_NAME, LOCK_NAME}
        self.written |= {n for n in names if self._is_file(n)}
        self.planned -= names
        self.foreign = [n for n in self.foreign if n not in names]
        self.save()

    def save(self) -> Path:
        """Write the manifest (atomically)."""
        from ..jsondata import dumps

        self.planned = {n for n in self.planned if n not in self.written}
        doc = {"format": MANIFEST_FORMAT, "written": sorted(self.written), "planned": sorted(self.planned),
               "foreign": self.foreign}  # fmt: skip
        return write_text(self.root / MANIFEST_NAME, dumps(doc, indent=1) + "\n")


@contextlib.contextmanager
def owned_output(path: str | Path, command: str, *, overwrite: bool = False,
                 flag: str = "--out") -> Iterator[OutputFolder]:  # fmt: skip
    """The output folder ``path`` locked by this run (:func:`~slopeland.verification.outdir.owned_folder`) with
    its manifest read (:meth:`OutputFolder.open`)."""
    with owned_folder(path, command, flag) as root:
        yield OutputFolder.open(root, overwrite=overwrite, flag=flag)
