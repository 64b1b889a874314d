"""What every landing of a command needs and what identifies the run: :class:`RunInputs`."""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

from ..monitors.sources import RequirementSources, as_sources, requirement_files
from .bundle import FileBundle

__all__ = ["RunInputs", "requirements_sha"]


def requirements_sha(sources: RequirementSources) -> str:
    """SHA-256 of every requirement file by file name, in load order (where the files live does not matter)."""
    from ..cosim.archive import sha256_file

    hashes: dict[str, str] = {}
    for f in requirement_files(sources):
        name = f.name if f.name not in hashes else f"{f.name}#{len(hashes)}"
        hashes[name] = sha256_file(f)
    return json.dumps(hashes)


@dataclass(frozen=True)
class RunInputs:
    """The plant FMU, its mapping and the requirement sources of a run, their SHA-256 (computed once, when made:
    :meth:`of`), and how the run names its plant on a replay command line (:attr:`plant_words`).

    Picklable and small: every task carries it. ``files`` (:meth:`shipped`) carries the files' content to
    workers that do not see this machine's files (a remote Dask cluster).
    """

    fmu_path: Path
    map_path: Path | None
    requirements: RequirementSources
    fmu_sha256: str
    map_sha256: str | None
    requirements_sha256: str
    plant: Path | None = None
    """The ``--plant`` given (None: the built-in Lander2D)."""
    fmi: int = 3
    """FMI version of the built-in plant (``--fmi``)."""
    files: FileBundle | None = None

    @classmethod
    def of(cls, fmu_path: Path, map_path: Path | None, requirements: RequirementSources, *,
           plant: Path | None = None, fmi: int = 3) -> RunInputs:  # fmt: skip
        """The inputs with their hashes (the one place the FMU, the mapping and the requirement files are hashed)."""
        from ..cosim.archive import sha256_file

        sources = as_sources(requirements)
        return cls(Path(fmu_path), Path(map_path) if map_path else None, sources, sha256_file(fmu_path),
                   sha256_file(map_path) if map_path else None, requirements_sha(sources), plant, fmi)  # fmt: skip

    @property
    def plant_words(self) -> list[str]:
        """The ``--plant`` / ``--fmi`` and ``--map`` words of a replay command (absolute paths)."""
        words = (["--plant", str(Path(self.plant).resolve())] if self.plant is not None
                 else ["--fmi", str(self.fmi)] if self.fmi != 3 else [])  # fmt: skip
        return words + (["--map", str(Path(self.map_path).resolve())] if self.map_path is not None else [])

    def shipped(self) -> RunInputs:
        """The same inputs with their files' content (:class:`FileBundle`) for workers on other machines."""
        return replace(self, files=FileBundle.collect(self.fmu_path, self.map_path, self.requirements))

    def local_paths(self) -> tuple[str, str | None, RequirementSources]:
        """(FMU, mapping, requirement sources) on this worker: the shipped files written once, else the paths."""
        if self.files is not None:
            return self.files.materialize()
        return str(self.fmu_path), str(self.map_path) if self.map_path else None, self.requirements
