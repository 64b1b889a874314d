"""FMU archives: bounded before anything is read or extracted, extracted once per content and run.

Limits, checked from the zip's central directory before a byte is extracted or parsed (defaults; each can be
changed with its environment variable, a positive integer, see docs/security.md):

- :data:`MAX_UNPACKED_BYTES` (``SLOPELAND_MAX_FMU_UNPACKED_BYTES``): total uncompressed size of the members;
- :data:`MAX_MEMBERS` (``SLOPELAND_MAX_FMU_MEMBERS``): number of members;
- :data:`MAX_MODEL_DESCRIPTION_BYTES` (``SLOPELAND_MAX_MODEL_DESCRIPTION_BYTES``): size of
  ``modelDescription.xml`` (every process that binds the plant parses it, at ~15x its size in memory).

The directory may lie (a tiny archive declaring small members that inflate to gigabytes): members are copied
with a byte count and the copy stops past the declared size (Python's zipfile also stops there and fails the
CRC), so the declared sizes are the bound. Member names must be relative paths without ``..``, backslashes or
drive letters ("zip slip"). A refused or failed extraction leaves nothing behind.

Extraction (:func:`extract_shared`): into a folder named by the archive's SHA-256 under the run's scratch folder
(:func:`~slopeland.verification.executors.scratch_folder`, shared by the workers of one executor and removed
when it closes), under a file lock so concurrent workers extract once and the others wait. Outside an
executor, a per-process folder in TMPDIR removed at exit.
"""

from __future__ import annotations

import atexit
import fcntl
import hashlib
import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import BinaryIO

from slopeland.errors import FMUError

from ..executors import scratch_folder
from ..validation import env_limit, regular_file

__all__ = [
    "MAX_MEMBERS",
    "MAX_MODEL_DESCRIPTION_BYTES",
    "MAX_UNPACKED_BYTES",
    "check_archive",
    "extract_shared",
    "fmi_version",
    "one_line",
    "sha256_file",
]

MAX_UNPACKED_BYTES = 1024**3
"""Largest total uncompressed size of an FMU archive (1 GiB)."""
MAX_MEMBERS = 10_000
"""Most members of an FMU archive."""
MAX_MODEL_DESCRIPTION_BYTES = 16 * 1024**2
"""Largest ``modelDescription.xml`` (16 MiB)."""
MODEL_DESCRIPTION = "modelDescription.xml"
_CHUNK = 1024 * 1024


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (libxml2 and FMPy messages can span several)."""
    return " ".join(str(exc).split())


def _check_file(fmu_path: Path) -> None:
    regular_file(fmu_path, FMUError, "FMU file", directory="give the .fmu archive itself (a zip file)",
                 role="an FMU")  # fmt: skip
    if not os.access(fmu_path, os.R_OK):
        raise FMUError(f"{fmu_path}: cannot read the FMU: permission denied")


def _bad_name(name: str) -> str | None:
    """Why a member name may not be extracted, or None."""
    parts = name.split("/")
    if "\\" in name or "\0" in name:
        return "backslash or NUL in the name"
    if name.startswith("/") or ":" in name:
        return "absolute path or drive letter"
    if ".." in parts:
        return "'..' in the path"
    return None


def _members(zf: zipfile.ZipFile, fmu_path: Path) -> list[zipfile.ZipInfo]:
    """The members of an open archive, within the limits and with safe names (raises FMUError)."""
    infos = zf.infolist()
    max_members = env_limit("SLOPELAND_MAX_FMU_MEMBERS", MAX_MEMBERS)
    if len(infos) > max_members:
        raise FMUError(f"{fmu_path}: {len(infos)} archive members, more than the limit of {max_members} "
                       "(SLOPELAND_MAX_FMU_MEMBERS)")  # fmt: skip
    total = sum(info.file_size for info in infos)
    max_total = env_limit("SLOPELAND_MAX_FMU_UNPACKED_BYTES", MAX_UNPACKED_BYTES)
    if total > max_total:
        raise FMUError(f"{fmu_path}: {total} bytes uncompressed, more than the limit of {max_total} "
                       "(SLOPELAND_MAX_FMU_UNPACKED_BYTES)")  # fmt: skip
    for info in infos:
        problem = _bad_name(info.filename)
        if problem:
            raise FMUError(f"{fmu_path}: refused archive member {info.filename!r} ({problem})")
    return infos


def _open(fmu_path: Path) -> zipfile.ZipFile:
    _check_file(fmu_path)
    try:
        return zipfile.ZipFile(fmu_path)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError):
        raise FMUError(f"{fmu_path}: not an FMU (not a zip archive)") from None


def check_archive(fmu_path: str | Path) -> set[str]:
    """Check an FMU archive against the limits; return its member names (raises FMUError)."""
    fmu_path = Path(fmu_path)
    with _open(fmu_path) as zf:
        infos = _members(zf, fmu_path)
    by_name = {info.filename: info for info in infos}
    description = by_name.get(MODEL_DESCRIPTION)
    if description is None:
        raise FMUError(f"{fmu_path}: not an FMU (no {MODEL_DESCRIPTION})")
    limit = env_limit("SLOPELAND_MAX_MODEL_DESCRIPTION_BYTES", MAX_MODEL_DESCRIPTION_BYTES)
    if description.file_size > limit:
        raise FMUError(f"{fmu_path}: {MODEL_DESCRIPTION} is {description.file_size} bytes, more than the limit of "
                       f"{limit} (SLOPELAND_MAX_MODEL_DESCRIPTION_BYTES)")  # fmt: skip
    return set(by_name)


def fmi_version(fmu_path: str | Path) -> int:
    """2 or 3: the ``fmiVersion`` of the root element of a checked archive's model description (FMUError else)."""
    from lxml import etree

    fmu_path = Path(fmu_path)
    try:
        with _open(fmu_path) as zf, zf.open(MODEL_DESCRIPTION) as f:
            _, root = next(etree.iterparse(f, events=("start",), resolve_entities=False, no_network=True))
    except etree.XMLSyntaxError as exc:
        raise FMUError(f"{fmu_path}: unreadable {MODEL_DESCRIPTION}: {one_line(exc)}") from None
    except (StopIteration, zipfile.BadZipFile, OSError, EOFError) as exc:
        raise FMUError(f"{fmu_path}: unreadable {MODEL_DESCRIPTION}: {one_line(exc) or 'empty'}") from None
    version = root.get("fmiVersion")
    if version is None:
        raise FMUError(f"{fmu_path}: {MODEL_DESCRIPTION} has no fmiVersion attribute (root element <{root.tag}>)")
    if version.startswith("2."):
        return 2
    if version.startswith("3."):
        return 3
    raise FMUError(f"{fmu_path}: FMI {version} is not supported (slopeland needs FMI 2.0 or 3.0 co-simulation)")


def _copy(src: BinaryIO, dst: BinaryIO, info: zipfile.ZipInfo, fmu_path: Path) -> None:
    """Copy one member, never more than its declared size."""
    left = info.file_size
    while chunk := src.read(min(_CHUNK, left + 1)):
        left -= len(chunk)
        if left < 0:
            raise FMUError(f"{fmu_path}: member {info.filename!r} is larger than the archive declares")
        dst.write(chunk)


def _extract(fmu_path: Path, dest: Path) -> None:
    """Extract into ``dest`` through a temporary sibling; nothing is left behind on failure."""
    part = Path(tempfile.mkdtemp(prefix=f".part-{dest.name}-", dir=dest.parent))
    try:
        with _open(fmu_path) as zf:
            for info in _members(zf, fmu_path):
                target = part / info.filename
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                with zf.open(info) as src, open(target, "wb") as dst:
                    _copy(src, dst, info, fmu_path)
        os.rename(part, dest)
    except FMUError:
        shutil.rmtree(part, ignore_errors=True)
        raise
    except Exception as exc:  # zipfile (bad CRC), zlib, OSError (disk full)
        shutil.rmtree(part, ignore_errors=True)
        raise FMUError(f"{fmu_path}: cannot extract FMU: {one_line(exc)}") from None
    except BaseException:
        shutil.rmtree(part, ignore_errors=True)
        raise


_PROCESS_FOLDER: list[Path] = []
_EXTRACTED: dict[tuple[str, int, int, str], Path] = {}


def _process_folder() -> Path:
    """This process's own extraction folder (outside an executor), removed at exit."""
    if not _PROCESS_FOLDER:
        folder = Path(tempfile.mkdtemp(prefix="slopeland-fmus-"))
        atexit.register(shutil.rmtree, folder, True)
        _PROCESS_FOLDER.append(folder)
    return _PROCESS_FOLDER[0]


_HASHES: dict[tuple[str, int, int], str] = {}
"""SHA-256 of the files hashed in this process, by :func:`file_key`."""


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes: the one hashing helper (run identity, manifests, provenance, the probe
    cache, extraction folders), computed once per process for each content (:func:`file_key`)."""
    key = file_key(path)
    if key not in _HASHES:
        sha = hashlib.sha256()
        with open(path, "rb") as f:
            while chunk := f.read(_CHUNK):
                sha.update(chunk)
        _HASHES[key] = sha.hexdigest()
    return _HASHES[key]


LIMIT_VARIABLES = ("SLOPELAND_MAX_FMU_MEMBERS", "SLOPELAND_MAX_FMU_UNPACKED_BYTES",
                   "SLOPELAND_MAX_MODEL_DESCRIPTION_BYTES")  # fmt: skip
"""The environment variables that set the archive limits: an archive checked under other limits is checked again."""


def limits_key() -> tuple[str | None, ...]:
    """The archive limits as set now (the values of :data:`LIMIT_VARIABLES`, None where unset)."""
    return tuple(os.environ.get(name) for name in LIMIT_VARIABLES)


def file_key(path: str | Path) -> tuple[str, int, int]:
    """A cache key of a file's present content: (resolved path, size, mtime [ns]); OSError when it is missing."""
    resolved = Path(path).resolve()
    st = resolved.stat()
    return str(resolved), st.st_size, st.st_mtime_ns


def extract_shared(fmu_path: str | Path) -> Path:
    """The extracted folder of an FMU archive: extracted once per content hash in the run's scratch folder."""
    fmu_path = Path(fmu_path)
    _check_file(fmu_path)
    scratch = scratch_folder()
    root = Path(scratch) if scratch and os.path.isdir(scratch) else _process_folder()
    key = (*file_key(fmu_path), str(root))
    known = _EXTRACTED.get(key)
    if known is not None and known.is_dir():
        return known
    dest = root / f"fmu-{sha256_file(fmu_path)[:24]}"
    with open(root / f".{dest.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another worker extracting the same FMU finishes first
        if not dest.is_dir():
            _extract(fmu_path, dest)
    _EXTRACTED[key] = dest
    return dest
