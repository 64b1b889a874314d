"""Where requirement specs come from: files, folders of ``*.toml`` files and the built-in set, in load order.

Light on purpose (no STL parser): the engine names a run's requirement sources, hashes their files and ships
them to workers without loading a requirement (:mod:`.requirements` parses them).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from slopeland.errors import SpecError

__all__ = ["BUILTIN", "RequirementSources", "as_sources", "default_requirements_path", "requirement_files"]

BUILTIN = "builtin"
"""The source token naming the requirement specs shipped with slopeland (``requirements/*.toml``)."""

RequirementSources = tuple[str, ...]
"""Where requirements come from: files, folders of ``*.toml`` files and :data:`BUILTIN`, in load order."""


def default_requirements_path() -> Path:
    """The built-in requirement specs (``requirements/*.toml`` shipped in the package)."""
    import slopeland.requirements

    return Path(slopeland.requirements.__file__).resolve().parent


def as_sources(sources: str | Path | Sequence[str | Path]) -> RequirementSources:
    """One source or several as a :data:`RequirementSources` tuple (plain strings: picklable, hashable)."""
    if isinstance(sources, str | Path):
        return (str(sources),)
    return tuple(str(s) for s in sources)


BUILTIN_FILES = ("landing.toml", "strict.toml", "estimation.toml", "envelope.toml")
"""The built-in specs in load order (the order they were added: reports and tables list the landing set first)."""


def requirement_files(sources: str | Path | Sequence[str | Path]) -> list[Path]:
    """The requirement files of the sources in load order: the built-in ones in :data:`BUILTIN_FILES` order, a
    folder's ``*.toml`` sorted by name, then the next source."""
    files: list[Path] = []
    for source in as_sources(sources):
        if source == BUILTIN:
            files += [default_requirements_path() / name for name in BUILTIN_FILES]
            continue
        path = Path(source)
        found = sorted(path.glob("*.toml")) if path.is_dir() else [path]
        if not found:
            raise SpecError(f"{path}: no *.toml requirement files")
        files += found
    return files
