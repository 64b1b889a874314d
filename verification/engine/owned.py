"""An output folder owned by a command with its interrupt guard armed from the instant the lock is held."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ..executors import Interrupted, pause_at, signals_deferred

if TYPE_CHECKING:
    from ..reports.manifest import OutputFolder

__all__ = ["owned_run"]


def owned_run(path: str | Path, command: str, body: Callable[[OutputFolder], int],
              on_interrupt: Callable[[OutputFolder, Interrupted], int], *, overwrite: bool = False,
              flag: str = "--out") -> int:  # fmt: skip
    """``body(folder)`` in the output folder ``path`` locked by this run; its exit code.

    SIGINT/SIGTERM at any instant after the lock is taken ends in ``on_interrupt(folder, interrupt)`` with the
    lock still held (it writes the partial reports and returns the exit code): the lock is taken with signals
    held back (:func:`~slopeland.verification.executors.signals_deferred`), so an interrupt arriving meanwhile is
    raised only once the guard is armed. An interrupt before the lock is taken, or a second one while
    ``on_interrupt`` writes, ends the command at once.
    """
    from ..reports.manifest import owned_output  # (the reports: only for a folder to own)

    folder: OutputFolder | None = None
    with contextlib.ExitStack() as stack:
        try:
            with signals_deferred():
                folder = stack.enter_context(owned_output(path, command, overwrite=overwrite, flag=flag))
            pause_at("owned")
            return body(folder)
        except Interrupted as exc:
            if folder is None:
                raise
            return on_interrupt(folder, exc)
