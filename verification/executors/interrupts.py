"""SIGINT and SIGTERM in the main process: :class:`Interrupted`, raised where the run waits, and held back while
workers start (:func:`signals_deferred`)."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Interrupted", "signals_deferred", "stop_on_signals"]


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
