"""SIGINT and SIGTERM in the main process: :class:`Interrupted`, raised where the run waits, and held back while
workers start (:func:`signals_deferred`); :func:`pause_at`, the test hook that stops a run at a named stage."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

__all__ = ["PAUSE_AT", "PAUSE_FILE", "Interrupted", "pause_at", "signals_deferred", "stop_on_signals"]

PAUSE_AT = "SLOPELAND_TEST_PAUSE_AT"
"""Test hook: the name of the stage at which a command stops and waits for a signal (:func:`pause_at`)."""
PAUSE_FILE = "SLOPELAND_TEST_PAUSE_FILE"
"""Test hook: the file a paused command writes (its pid and the stage) when it reaches the stage."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM reached the main process: the run stops its workers and keeps what finished."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """128 + the signal number: 130 for SIGINT, 143 for SIGTERM (what a shell reports)."""
        return 128 + self.signum


_DEFERRING: list[bool] = []
_PENDING: list[int] = []


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Inside :func:`stop_on_signals`, hold an interrupt back until the block ends (then raise it).

    Used while pool workers start: a worker whose start is interrupted is unknown to its pool, outlives it and
    fails noisily (a traceback from the fork server); the signal waits the second a start takes.
    """
    _DEFERRING.append(True)
    try:
        yield
    finally:
        _DEFERRING.pop()
        if not _DEFERRING and _PENDING:
            signum = _PENDING[0]
            _PENDING.clear()
            raise Interrupted(signum)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Inside, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread; the old handlers return after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        if _DEFERRING:
            _PENDING.append(signum)
            return
        raise Interrupted(signum)

    old = {signum: signal.signal(signum, handler) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, previous in old.items():
            signal.signal(signum, previous)


_ARRIVALS: dict[str, int] = {}


def pause_at(stage: str) -> None:
    """Test hook: when :data:`PAUSE_AT` names ``stage`` (``flying``, or ``flying:3`` for its third arrival),
    write :data:`PAUSE_FILE` and wait here until a signal ends the wait (SIGINT/SIGTERM raise
    :class:`Interrupted`). Tests send the signal at each named stage of a command this way, never by sleeping;
    nothing sets the variable in normal use. The stages: ``owned`` (the output folder locked), ``planned`` (its
    files claimed), ``flying`` (a landing finished and handed to the command), ``tail`` (re-simulation and the
    falsifying cases' replays), ``reports`` (before the reports are written). A process pauses once: the partial
    reports written after the signal pass the same stage again without stopping."""
    wanted = os.environ.get(PAUSE_AT, "")
    name, _, nth = wanted.partition(":")
    if name != stage or _ARRIVALS.get("paused"):
        return
    _ARRIVALS[stage] = arrival = _ARRIVALS.get(stage, 0) + 1
    if arrival != (int(nth) if nth.isdigit() else 1):
        return
    _ARRIVALS["paused"] = 1
    marker = os.environ.get(PAUSE_FILE)
    if marker:
        Path(marker).write_text(f"{os.getpid()} {stage}\n", encoding="utf-8")
    while True:
        time.sleep(0.02)
