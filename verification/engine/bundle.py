"""The input files of a campaign (plant FMU, mapping, requirement specs) as bytes that travel with the tasks.

Workers of a remote Dask cluster do not see the client's files. A :class:`FileBundle` carries their content;
:meth:`FileBundle.materialize` writes it once per worker machine into a folder named by its SHA-256 (atomically,
so concurrent workers agree) and returns local paths. Identical bundles pickle once per Dask task chunk.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from slopeland.errors import ConfigError

from ..monitors.sources import RequirementSources, requirement_files


@dataclass(frozen=True)
class FileBundle:
    """File name -> content for the FMU, the optional mapping and the requirement TOML files."""

    fmu: tuple[str, bytes]
    mapping: tuple[str, bytes] | None
    requirements: tuple[tuple[str, bytes], ...]

    @classmethod
    def collect(cls, fmu_path: Path, map_path: Path | None, requirements: RequirementSources) -> FileBundle:
        """Read the files a sweep needs (``requirements``: the requirement sources, see :func:`requirement_files`).

        Requirement files are renamed ``<position>-<name>`` so that files of the same name from two folders do not
        collide and the folder they are written to loads them in the same order.
        """
        req_files = requirement_files(requirements)
        width = len(str(len(req_files)))
        try:
            return cls(
                (fmu_path.name, fmu_path.read_bytes()),
                (map_path.name, map_path.read_bytes()) if map_path else None,
                tuple((f"{i:0{width}d}-{f.name}", f.read_bytes()) for i, f in enumerate(req_files)),
            )
        except OSError as exc:
            raise ConfigError(f"cannot read a campaign input file: {exc}") from None

    def digest(self) -> str:
        sha = hashlib.sha256()
        for name, data in (self.fmu, *([self.mapping] if self.mapping else []), *self.requirements):
            sha.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
        return sha.hexdigest()

    def materialize(self, root: Path | None = None) -> tuple[str, str | None, RequirementSources]:
        """Write the files under ``root`` (default: the temp folder) once; return (fmu, mapping, requirements)."""
        from ..outdir import inside

        folder = (root or Path(tempfile.gettempdir()) / "slopeland-bundles") / self.digest()
        req_dir = folder / "requirements"
        for path, data in (
            (inside(folder, self.fmu[0]), self.fmu[1]),
            *([(inside(folder, self.mapping[0]), self.mapping[1])] if self.mapping else []),
            *((inside(req_dir, name), data) for name, data in self.requirements),
        ):
            _write_once(path, data)
        return str(folder / self.fmu[0]), str(folder / self.mapping[0]) if self.mapping else None, (str(req_dir),)


def _write_once(path: Path, data: bytes) -> None:
    if path.is_file() and path.stat().st_size == len(data):
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".part-")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)
