"""Output folders: owned by one run at a time, written without following links, names that stay inside them.

- :func:`output_folder` resolves ``--out`` (a symbolic link is followed once: the real folder is what is
  reported, locked and written) and refuses the file-system root and the home folder.
- :func:`owned_folder` creates the folder (or checks the one given) and holds an advisory lock on
  ``<folder>/.slopeland.lock`` (``fcntl.flock``, opened without following links) for as long as the run writes
  into it. The operating system releases the lock when the holder exits, however it exits (SIGKILL included),
  so a crashed run never leaves the folder locked. A second run into the same folder stops at once with one
  line naming the holder::

      out/verify: in use by another slopeland run (pid 4711, 'slopeland verify --out out/verify', started
      2026-01-05 14:03:12); wait for it to finish or choose another --out

  The lock file holds the holder as JSON while locked and is removed when the run ends (also when it was
  refused); a run that locks a file checks that the path still names it, so a file removed by its previous
  holder is never locked by two runs. A folder the run created and left empty is removed too.
- :func:`replacing` is the one way a file is written: into a temporary file in the target's folder, renamed
  over the target when complete. A symbolic link at the target is replaced, never followed; a folder on the
  way that is a symbolic link (or lies under one) is refused; a full disk, a file-size or quota limit is one
  :class:`~slopeland.errors.OutputError` naming the folder.
- :func:`inside` joins a file name from the data (a scenario id) to an output folder and refuses anything that
  would land outside it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import secrets
import stat
import time
from collections.abc import Iterator
from pathlib import Path

from slopeland.errors import ConfigError, OutputError

__all__ = [
    "LOCK_NAME",
    "disk_full",
    "ensure_folder",
    "holder_of",
    "inside",
    "output_folder",
    "owned_folder",
    "prepare_file",
    "prepare_folder",
    "replacing",
    "write_error",
    "write_text",
]

LOCK_NAME = ".slopeland.lock"
DISK_FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
"""Errors of a full disk, a file-size limit (``ulimit -f``) and a quota: the folder is named, not the file."""
_UMASK = os.umask(0o022)
os.umask(_UMASK)
_TEMP_TRIES = 100
"""Random temporary names tried before :func:`replacing` gives up (a clash is one in 4 billion)."""


_REASONS = {errno.ENOSPC: "the disk is full", errno.EFBIG: "a file-size limit was reached (ulimit -f)",
            errno.EDQUOT: "the disk quota is exhausted"}  # fmt: skip


def disk_full(exc: BaseException) -> int | None:
    """The errno of :data:`DISK_FULL` ``exc`` stands for (also when a library put it only in its message)."""
    if isinstance(exc, OSError) and exc.errno in DISK_FULL:
        return exc.errno
    text = str(exc)
    return next((code for code in DISK_FULL if os.strerror(code) in text), None)


def write_error(exc: BaseException, folder: str | Path) -> OutputError:
    """The one-line :class:`OutputError` of a failed write into ``folder`` (a full disk said so in words)."""
    code = disk_full(exc)
    if code is None:
        return OutputError(f"{folder}: cannot write: {getattr(exc, 'strerror', None) or exc}")
    return OutputError(f"{folder}: cannot write: {_REASONS[code]} ({os.strerror(code)})")


def _refuse_root_or_home(path: Path, given: str | Path, flag: str) -> None:
    try:
        home = Path.home().resolve()
    except (RuntimeError, KeyError):  # no home folder known
        home = None
    if path == Path(path.anchor):
        raise ConfigError(f"{flag} {given}: is the file-system root; give a folder of its own (e.g. {path / 'out'})")
    if path == home:
        raise ConfigError(f"{flag} {given}: is your home folder; give a folder of its own (e.g. {path / 'out'})")


def _make_folder(path: Path, flag: str) -> Path:
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{flag} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: cannot create the folder: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {path}: the folder is not writable")
    return path


def output_folder(path: str | Path, flag: str = "--out") -> Path:
    """``path`` resolved (links followed) and checked: not the file-system root nor the home folder."""
    resolved = Path(path).resolve()
    _refuse_root_or_home(resolved, path, flag)
    return resolved


def prepare_folder(path: str | Path, flag: str = "--out") -> Path:
    """``path`` as an existing output folder (resolved, created with its parents); a file, the root, the home
    folder or an unwritable place is one error."""
    return _make_folder(output_folder(path, flag), flag)


def prepare_file(path: str | Path, flag: str) -> Path:
    """``path`` as a file to write (its folder resolved and created): not a folder, and when it exists a regular
    file or a link (replaced); a device, FIFO or socket is refused (one error otherwise)."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{flag} {path}: is a folder; give a file name (e.g. {path / 'landing.rrd'})")
    try:
        st = os.lstat(path)
    except OSError:
        st = None
    if st is not None and not (stat.S_ISREG(st.st_mode) or stat.S_ISLNK(st.st_mode)):
        raise ConfigError(f"{flag} {path}: not a regular file (a device, FIFO or socket is never written to)")
    folder = _make_folder(Path(path.parent if str(path.parent) else ".").resolve(), flag)
    return folder / path.name


def _no_link(folder: Path) -> None:
    if os.path.realpath(folder) != str(folder):
        raise ConfigError(
            f"{folder}: is a symbolic link (or lies under one); slopeland does not write through links: "
            "remove the link or choose another --out"
        )


def ensure_folder(folder: str | Path) -> Path:
    """``folder`` created if missing; refused, before anything is created, when it or a folder above it is a
    symbolic link (nothing is written through a link) or when something else stands there."""
    folder = Path(os.path.abspath(folder))
    existing = folder
    while not os.path.lexists(existing):
        existing = existing.parent
    _no_link(existing)
    try:
        os.makedirs(folder, exist_ok=True)
    except FileExistsError:
        raise ConfigError(f"{folder}: exists and is not a folder") from None
    except OSError as exc:
        if disk_full(exc):
            raise write_error(exc, folder) from None
        raise OutputError(f"{folder}: cannot create the folder: {exc.strerror or exc}") from None
    _no_link(folder)
    return folder


@contextlib.contextmanager
def replacing(target: str | Path) -> Iterator[Path]:
    """A temporary file in ``target``'s folder (same suffix) to write; renamed over ``target`` when the block
    completes, removed when it fails. A link at ``target`` is replaced, not followed (see the module doc)."""
    target = Path(target)
    folder = ensure_folder(target.parent)
    if target.is_dir() and not target.is_symlink():
        raise ConfigError(f"{target}: is a folder; slopeland writes a file of that name there")
    tmp: Path | None = None  # named before it is created: an interrupt at any instant still finds it to remove
    try:
        for _ in range(_TEMP_TRIES):
            tmp = folder / f".{target.stem[:48]}-{secrets.token_hex(4)}{target.suffix}"
            try:
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o600)
                break
            except FileExistsError:
                tmp = None  # someone else's: not ours to remove
            except OSError as exc:
                tmp = None
                raise write_error(exc, folder) from None
        else:
            raise OutputError(f"{folder}: no free temporary file name in {_TEMP_TRIES} tries")
        os.fchmod(fd, 0o666 & ~_UMASK)
        os.close(fd)
        yield tmp
        os.replace(tmp, target)
    except BaseException as exc:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        if not isinstance(exc, OutputError) and disk_full(exc):
            raise write_error(exc, folder) from None
        raise


def write_text(target: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``target`` through :func:`replacing`; return ``target``."""
    with replacing(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def holder_of(folder: str | Path) -> dict | None:
    """What the lock file of ``folder`` says about its holder (None when empty, unreadable or a link)."""
    try:
        fd = os.open(Path(folder) / LOCK_NAME, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        text = os.read(fd, 65536).decode("utf-8") if stat.S_ISREG(os.fstat(fd).st_mode) else ""
        holder = json.loads(text) if text.strip() else None
        return holder if isinstance(holder, dict) else None
    except (OSError, ValueError, RecursionError):  # anything but a holder's note: no holder to name
        return None
    finally:
        os.close(fd)


def _holder_text(holder: dict | None) -> str:
    if not holder:
        return "another slopeland run"
    started = holder.get("started", 0)
    started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started if isinstance(started, int | float) else 0))
    return f"another slopeland run (pid {holder.get('pid')}, {holder.get('command')!r}, started {started})"


def _open_lock(lock_path: Path, flag: str) -> tuple[int, os.stat_result]:
    """The lock file, opened without following a link, and its stat (a link or non-file is refused)."""
    flags = os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK
    try:
        fd = os.open(lock_path, flags, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ConfigError(
                f"{lock_path}: is a symbolic link; slopeland does not write through links: remove it"
            ) from None
        raise ConfigError(f"{flag} {lock_path.parent}: cannot create {LOCK_NAME}: {exc.strerror or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise ConfigError(f"{lock_path}: not a regular file; remove it")
    return fd, st


def _lock(folder: Path, flag: str) -> int:
    """A descriptor of ``folder``'s lock file holding the lock (raises ConfigError when another run holds it)."""
    lock_path = folder / LOCK_NAME
    for _ in range(20):  # the path may name a new file after its previous holder removed the old one
        fd, st = _open_lock(lock_path, flag)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EACCES):
                raise ConfigError(f"{flag} {folder}: cannot lock {LOCK_NAME}: {exc.strerror}") from None
            raise ConfigError(
                f"{folder}: in use by {_holder_text(holder_of(folder))}; wait for it to finish or choose another {flag}"
            ) from None
        try:
            now = os.lstat(lock_path)
        except FileNotFoundError:
            now = None
        if now is not None and (now.st_ino, now.st_dev) == (st.st_ino, st.st_dev):
            return fd
        os.close(fd)
    raise ConfigError(f"{flag} {folder}: cannot lock {LOCK_NAME}: it keeps being replaced")


@contextlib.contextmanager
def owned_folder(path: str | Path, command: str, flag: str = "--out") -> Iterator[Path]:
    """Create/check the folder (:func:`prepare_folder`) and hold its lock inside the block; raise ConfigError
    when another run holds it. Yields the resolved folder. ``command`` says who holds it (shown to a second
    run), e.g. the command line."""
    resolved = output_folder(path, flag)
    created = not resolved.exists()
    folder = _make_folder(resolved, flag)
    try:
        fd = _lock(folder, flag)
    except BaseException:
        _remove_if_empty(folder, created)
        raise
    try:
        holder = {"pid": os.getpid(), "command": command, "started": time.time()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode("utf-8"), 0)
        yield folder
    finally:
        with contextlib.suppress(OSError):
            os.unlink(folder / LOCK_NAME)  # while still locked: a waiting run then locks a new file
        os.close(fd)  # closing the descriptor releases the lock
        _remove_if_empty(folder, created)


def _remove_if_empty(folder: Path, created: bool) -> None:
    if created:
        with contextlib.suppress(OSError):
            folder.rmdir()  # only when empty


def inside(folder: str | Path, *names: str) -> Path:
    """``folder / names...``, each a single file or folder name: a separator, ``.``, ``..`` or NUL is refused."""
    for name in names:
        if not name or name in (".", "..") or "/" in name or "\0" in name:
            raise ConfigError(f"{name!r}: not a file name inside {folder} (names of outputs come from ids)")
    return Path(folder).joinpath(*names)
