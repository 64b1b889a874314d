"""Hostile FMU archives for the tests (test_archive.py, test_hostile.py), made small, and the member-by-member
FMU copy the doctored test FMUs are made with (:func:`copy_fmu`, also used by ``altplant``).

Holds no tests. Every archive is a few kilobytes: a "bomb" is a zip whose central directory declares a size it
does not hold (the bytes are patched after writing), or a member whose content compresses ~1000:1 and is
produced chunk by chunk, never a gigabyte on disk.
"""

from __future__ import annotations

import struct
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path

Edit = Callable[[str, bytes], tuple[str, bytes] | None]


def copy_fmu(src: Path, dst: Path, edit: Edit | None = None, extra: Iterable[tuple[str, bytes]] = ()) -> Path:
    """Copy an FMU member by member; ``edit(name, data)`` returns (name, data) or None (drop); ``extra`` members
    are appended."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            result = (info.filename, zin.read(info.filename)) if edit is None else edit(info.filename, zin.read(info))
            if result is not None:
                zout.writestr(*result)
        for name, data in extra:
            zout.writestr(name, data)
    return dst


def replace_model_description(src: Path, dst: Path, xml: bytes) -> Path:
    """``src`` with another modelDescription.xml."""
    return copy_fmu(src, dst, lambda name, data: (name, xml if name == "modelDescription.xml" else data))


def declare_size(path: Path, member: str, size: int) -> Path:
    """Patch the central directory so that ``member`` declares ``size`` uncompressed bytes (a lying header)."""
    data = bytearray(path.read_bytes())
    name = member.encode()
    pos = data.find(b"PK\x01\x02")
    while pos >= 0:
        name_len = struct.unpack_from("<H", data, pos + 28)[0]
        if bytes(data[pos + 46 : pos + 46 + name_len]) == name:
            struct.pack_into("<I", data, pos + 24, size)
            path.write_bytes(bytes(data))
            return path
        pos = data.find(b"PK\x01\x02", pos + 4)
    raise KeyError(member)


def compressible_member(path: Path, name: str, size: int, fill: bytes = b"\0") -> Path:
    """Add a member of ``size`` bytes of ``fill`` to a zip, written in 1 MiB chunks (deflate: ~1000:1)."""
    chunk = fill * (1024 * 1024 // len(fill))
    with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as z, z.open(name, "w", force_zip64=True) as f:
        left = size
        while left > 0:
            f.write(chunk[: min(left, len(chunk))])
            left -= len(chunk)
    return path


USER_FILES = {
    "plots/holiday.png": b"\x89PNG holiday",
    "traces/mydata.parquet": b"PAR1 my data",
    "recordings/talk.rrd": b"RRF2 my talk",
    "report/plots/holiday.png": b"\x89PNG holiday again",
    "report/traces/mine.parquet": b"PAR1 mine",
    "histograms/mine.png": b"\x89PNG mine",
    "sensitivity/mine.png": b"\x89PNG mine too",
    "falsifying/notes.toml": b"# my notes",
    "thesis/chapter1.tex": b"\\chapter{One}",
}
"""A user's files whose names match slopeland's output layouts (``plots/*.png``, ``traces/*.parquet``, ...)
without being a name any command writes."""


def user_folder(root: Path, victim: Path, links: Iterable[str] = ()) -> Path:
    """A user's folder ``root`` holding :data:`USER_FILES` and, at each of ``links`` (names a command writes), a
    symbolic link to a file of the same name in ``victim`` (a folder outside, created with its files), plus a link
    ``shortcut`` to the victim folder itself."""
    victim.mkdir(parents=True, exist_ok=True)
    for name, data in USER_FILES.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(data)
    for name in links:
        target = victim / name.replace("/", "_")
        target.write_bytes(b"the victim's " + name.encode())
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).symlink_to(target)
    (root / "shortcut").symlink_to(victim, target_is_directory=True)
    return root


def snapshot(root: Path) -> dict[str, bytes | str]:
    """Every file under ``root`` (its bytes) and every link (its target), links never followed."""
    found: dict[str, bytes | str] = {}
    for path in sorted(root.rglob("*")):
        name = path.relative_to(root).as_posix()
        if path.is_symlink():
            found[name] = f"-> {path.readlink()}"
        elif path.is_file():
            found[name] = path.read_bytes()
    return found
