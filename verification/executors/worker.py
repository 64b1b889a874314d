"""What runs inside a supervised worker process: its start (scratch folder, death with its parent) and each item
(killable at once, timed, its phase on disk so the parent can say what the worker was doing if it dies).

Each item has a marker file in the executor's scratch folder, ``item-<n>``, holding the worker's pid and, while
a user's code runs, what it is doing (:func:`mark_phase`: ``{"subject": "controller 'm:C'", "when": "during
construction"}``). The worker removes it when the item returns; the parent reads a marker left behind by a
worker that died or hung, and notices a worker that vanished with exit status 0 (which the pool itself does
not report) by its pid.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from slopeland.errors import SlopelandError, ended_by, foreign_exit

__all__ = ["ItemFailed", "die_with_parent", "landing_time_limit_s", "mark_phase", "new_scratch", "process_alive",
           "read_marker", "run_item", "scratch_folder", "start_worker", "use_scratch", "watch_owner"]  # fmt: skip

PR_SET_PDEATHSIG = 1
"""``prctl`` option (Linux): the signal a process gets when its parent dies."""
OWNER_POLL_S = 0.25
"""How often a worker checks that the process owning it still runs [s]."""

_SCRATCH: list[str] = []
"""The scratch folder of the executor whose item this process runs (set in each worker at its start)."""
_MARKER: list[str] = []
"""The marker file of the item this process runs now (empty outside an item)."""
_LANDING_LIMIT_S: list[float | None] = [None]
"""The time limit of one landing of the item this process runs now (None: none, or outside an item)."""


def landing_time_limit_s() -> float | None:
    """The time limit of one landing of the item this worker runs now [s] (an item of K landings has K of them;
    None outside a supervised worker's item, or without a limit): what a batch watches its steps against."""
    return _LANDING_LIMIT_S[0]


class ItemFailed(SlopelandError, RuntimeError):
    """An item ended by ``sys.exit`` or a ``KeyboardInterrupt`` of its own code (the item's failure, in words)."""


def scratch_folder() -> str | None:
    """The folder the workers of the current executor share for files made once per run (extracted FMUs).

    Each executor creates one in TMPDIR (``slopeland-run-*``) and removes it when it closes; None outside one.
    """
    return _SCRATCH[-1] if _SCRATCH else None


def new_scratch() -> str:
    return tempfile.mkdtemp(prefix="slopeland-run-")


def use_scratch(folder: str | None) -> None:
    """Items of this process share ``folder`` from now on (None: as before it; the serial executor sets it per
    item and sets it back after)."""
    if folder is None:
        _SCRATCH.pop()
    else:
        _SCRATCH.append(folder)


def die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies, however it dies (``PR_SET_PDEATHSIG``), so no worker
    outlives a killed run; exit at once if the parent died while the request was made. A no-op where ``prctl``
    is missing."""
    import ctypes

    parent = os.getppid()
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return
    if prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0 and os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGKILL)  # orphaned meanwhile: nobody is waiting for this worker


def process_alive(pid: int) -> bool:
    """True while process ``pid`` runs (a zombie, dead but not yet reaped, is gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state != "Z"


def watch_owner(owner: int, poll_s: float = OWNER_POLL_S) -> None:
    """Kill this process (SIGKILL) as soon as process ``owner`` is gone, from a daemon thread.

    A fork server's workers are its children, not their owner's, and the fork server lives as long as any of
    them (each holds its "alive" pipe), so ``PR_SET_PDEATHSIG`` alone would keep them alive after a SIGKILLed
    owner: the watch ends them (an FMU's C code runs without the GIL, so the watch runs while it hangs)."""
    import threading

    def watch() -> None:
        while process_alive(owner):
            time.sleep(poll_s)
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="slopeland-owner-watch", daemon=True).start()


def start_worker(folder: str, owner: int) -> None:
    """Pool worker initializer: share the executor's scratch ``folder``; die with the parent and with the
    ``owner`` (the process whose executor started this worker)."""
    die_with_parent()
    watch_owner(owner)
    _SCRATCH[:] = [folder]


def mark_phase(subject: str | None, when: str = "") -> None:
    """Note what this worker does now (``subject`` such as ``"controller 'm:C'"``, ``when`` such as ``"during
    construction"``), or None when that is over; if the worker dies or hangs meanwhile, its outcome names it.
    Outside a supervised worker's item: nothing."""
    if not _MARKER:
        return
    _write_marker(_MARKER[-1], {"pid": os.getpid(), "subject": subject, "when": when} if subject else None)


def _write_marker(path: str, content: dict[str, Any] | None) -> None:
    if content is None:
        content = {"pid": os.getpid()}
    tmp = f"{path}.{os.getpid()}"
    with contextlib.suppress(OSError):  # a marker is a courtesy: never the item's failure
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(content, f)
        os.replace(tmp, path)


def read_marker(path: str | Path) -> dict[str, Any] | None:
    """The content of an item's marker (None when there is none or it cannot be read)."""
    try:
        value = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def run_item(
    fn: Callable[[Any], Any], item: Any, marker: str, landing_limit_s: float | None = None
) -> tuple[Any, float]:
    """Run ``fn(item)`` in a pool worker whose SIGTERM takes effect at once, even inside a hung C call; return the
    value and the seconds it took (the parent enforces the time limit on those too); ``landing_limit_s`` the time
    limit of each landing of the item (:func:`landing_time_limit_s`).

    pebble's workers handle SIGTERM in Python (clean exit), which a thread stuck in an FMU never runs, so a
    timed-out item would cost pebble's 3 s grace before SIGKILL, during which its pool manager waits. Our
    workers hold nothing that needs a clean exit (results travel only when an item returns). ``sys.exit`` or a
    ``KeyboardInterrupt`` raised by the item's own code is its failure (:class:`ItemFailed`), never the pool's.
    """
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # pebble's workers ignore it too; only the main process decides
    _MARKER[:] = [marker]
    _LANDING_LIMIT_S[0] = landing_limit_s
    _write_marker(marker, None)
    start = time.monotonic()
    try:
        return fn(item), time.monotonic() - start
    except BaseException as exc:
        if isinstance(exc, Exception) or not foreign_exit(exc):
            raise
        phase = read_marker(marker) or {}
        where = f"{phase['subject']} " if phase.get("subject") else "the worker's item "
        raise ItemFailed(f"{where}{ended_by(exc)} {phase.get('when') or ''}".rstrip()) from None
    finally:
        _MARKER.clear()
        _LANDING_LIMIT_S[0] = None
        with contextlib.suppress(OSError):
            os.unlink(marker)
