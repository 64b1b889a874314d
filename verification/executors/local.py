"""Executors on this machine: :class:`SerialExecutor` (this process) and :class:`PebbleExecutor` (supervised
worker processes)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from slopeland.errors import OutputError, ended_by, foreign_exit

from .base import Executor, Item, Outcome
from .interrupts import signals_deferred
from .supervision import describe_exception, supervise, worker_context
from .worker import new_scratch, start_worker, use_scratch

__all__ = ["PebbleExecutor", "SerialExecutor"]


class SerialExecutor(Executor):
    """In this process, one item after another. Not crash-safe and no time limit (see the package docstring)."""

    name = "serial"
    crash_safe = False

    def __init__(self, scratch: bool = True) -> None:
        self._scratch: str | None = None
        self._use = scratch
        """Whether the items share a scratch folder of this executor (a Dask worker's own items do not)."""

    def run(self, fn: Callable[[Any], Any], items: Iterable[Item]) -> Iterator[Outcome]:
        if self._scratch is None and self._use:
            self._scratch = new_scratch()
        for index, item in items:
            if self._scratch is not None:
                use_scratch(self._scratch)
            try:
                outcome = Outcome(index, fn(item))
            except OutputError:
                raise
            except Exception as exc:  # an item's failure is its outcome, never the run's
                outcome = Outcome(index, error=describe_exception(exc))
            except BaseException as exc:  # its own sys.exit or KeyboardInterrupt (never slopeland's interrupts)
                if not foreign_exit(exc):
                    raise
                outcome = Outcome(index, error=f"the item {ended_by(exc)}")
            finally:
                if self._scratch is not None:
                    use_scratch(None)
            yield outcome

    def close(self) -> None:
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)


class PebbleExecutor(Executor):
    """Supervised local worker processes with a per-item time limit (``timeout_s``, None = none).

    The workers die with this process (``PR_SET_PDEATHSIG``, also when it is SIGKILLed); see
    :mod:`.supervision` for what the parent watches. ``plots``: the workers will draw (the fork server preloads
    matplotlib, :func:`~.supervision.worker_context`).
    """

    name = "processes"

    def __init__(self, workers: int | None = None, timeout_s: float | None = None,
                 context: str | None = None, plots: bool = True) -> None:  # fmt: skip
        import pebble

        self.workers = max(1, workers or os.cpu_count() or 1)
        self.timeout_s = timeout_s
        self._closed = False
        try:
            with signals_deferred():  # scratch folder and workers exist completely, or not at all
                self._scratch = new_scratch()
                self._pool = pebble.ProcessPool(max_workers=self.workers, max_tasks=0, initializer=start_worker,
                                                initargs=(self._scratch, os.getpid()),
                                                context=worker_context(context, plots))  # fmt: skip
                self._pool.schedule(os.getpid)  # starts every worker now
        except BaseException:  # the deferred interrupt: nothing may outlive this executor
            self.close()
            raise

    def run(self, fn: Callable[[Any], Any], items: Iterable[Item]) -> Iterator[Outcome]:
        # items in flight: enough to keep workers busy, little lost work on a kill
        return supervise(self._pool, fn, items, self.timeout_s, self._scratch, window=4 * self.workers)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                if hasattr(self, "_pool"):  # (an interrupted __init__ may not have made it)
                    self._pool.stop()
                    self._pool.join()
            finally:
                if hasattr(self, "_scratch"):
                    shutil.rmtree(self._scratch, ignore_errors=True)
