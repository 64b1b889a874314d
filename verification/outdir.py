"""Output folders: owned by one run at a time, and names that stay inside them.

:func:`owned_folder` creates an output folder (or checks the one given) and holds an advisory lock on
``<folder>/.slopeland.lock`` (``fcntl.flock``) for as long as the run writes into it. The operating system
releases the lock when the holder exits, however it exits (SIGKILL included), so a crashed run never leaves the
folder locked. A second run into the same folder stops at once with one line naming the holder::

    out/verify: in use by another slopeland run (pid 4711, 'slopeland verify --out out/verify', started
    2026-01-05 14:03:12); wait for it to finish or choose another --out

The lock file stays in the folder (deleting it would let two runs lock two different files); it holds the
current holder as JSON while locked and is empty otherwise.

:func:`inside` joins a file name from the data (a scenario id) to an output folder and refuses anything that
would land outside it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import time
from collections.abc import Iterator
from pathlib import Path

from slopeland.errors import ConfigError

__all__ = ["LOCK_NAME", "holder_of", "inside", "owned_folder", "prepare_file", "prepare_folder"]

LOCK_NAME = ".slopeland.lock"


def prepare_folder(path: str | Path, flag: str = "--out") -> Path:
    """``path`` as an existing folder (created with its parents); a file or an unwritable place is one error."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{flag} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: cannot create the folder: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {path}: the folder is not writable")
    return path


def prepare_file(path: str | Path, flag: str) -> Path:
    """``path`` as a file to write: not a folder, its parent folder created (one error otherwise)."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{flag} {path}: is a folder; give a file name (e.g. {path / 'landing.rrd'})")
    prepare_folder(path.parent if str(path.parent) else Path("."), flag)
    return path


def holder_of(folder: str | Path) -> dict | None:
    """What the lock file of ``folder`` says about its holder (None when empty or unreadable)."""
    try:
        text = (Path(folder) / LOCK_NAME).read_text(encoding="utf-8")
        return json.loads(text) if text.strip() else None
    except (OSError, ValueError):
        return None


def _holder_text(holder: dict | None) -> str:
    if not holder:
        return "another slopeland run"
    started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(holder.get("started", 0)))
    return f"another slopeland run (pid {holder.get('pid')}, {holder.get('command')!r}, started {started})"


@contextlib.contextmanager
def owned_folder(path: str | Path, command: str, flag: str = "--out") -> Iterator[Path]:
    """Create/check the folder and hold its lock inside the block; raise ConfigError when another run holds it.

    ``command`` says who holds it (shown to a second run), e.g. the command line.
    """
    folder = prepare_folder(path, flag)
    lock_path = folder / LOCK_NAME
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise ConfigError(f"{flag} {folder}: cannot create {LOCK_NAME}: {exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EACCES):
                raise ConfigError(f"{flag} {folder}: cannot lock {LOCK_NAME}: {exc.strerror}") from None
            raise ConfigError(
                f"{folder}: in use by {_holder_text(holder_of(folder))}; wait for it to finish or choose another {flag}"
            ) from None
        holder = {"pid": os.getpid(), "command": command, "started": time.time()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode("utf-8"), 0)
        try:
            yield folder
        finally:
            os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def inside(folder: str | Path, *names: str) -> Path:
    """``folder / names...``, each a single file or folder name: a separator, ``.``, ``..`` or NUL is refused."""
    for name in names:
        if not name or name in (".", "..") or "/" in name or "\0" in name:
            raise ConfigError(f"{name!r}: not a file name inside {folder} (names of outputs come from ids)")
    return Path(folder).joinpath(*names)
