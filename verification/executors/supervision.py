"""The parent's side of supervised workers: schedule items on a pebble pool, watch them, and say in one line why
an item did not return (crash, time limit, exit, what its worker was doing then).

Beyond what the pool reports itself (a worker that died of a signal or exited non-zero, an item past its time
limit), :func:`supervise` notices a worker that vanished with exit status 0 (``os._exit(0)``, C ``exit(0)`` in
an FMU or a user's controller: the pool ignores such exits and would wait for the time limit) by the pid in its
item's marker, and enforces the time limit on the item's own measured time too (a pool checks it a few times a
second, so a short limit could pass unnoticed).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import itertools
import multiprocessing
import signal
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from slopeland.errors import OutputError, SlopelandError

from .base import Item, Outcome, time_units
from .worker import process_alive, read_marker, run_item

__all__ = ["PRELOAD", "describe_exception", "exit_text", "killed_from_outside", "outside_exit", "supervise",
           "worker_context"]  # fmt: skip

POLL_S = 0.5
"""How often the parent looks for vanished workers while it waits [s]."""
VANISHED_POLLS = 2
"""Polls a vanished worker's item waits for the pool's own report (a non-zero exit) before it is exit 0."""
_OUTSIDE_SIGNALS = (signal.SIGKILL, signal.SIGTERM)
"""Signals a worker dies of when killed from outside: slopeland's own SIGTERMs (time limit, stop) are never
reported as a crash (a time limit is a timeout; after a stop, outcomes are no longer read)."""


def killed_from_outside(exc: BaseException) -> bool:
    """True when a worker died of SIGKILL/SIGTERM it was not sent by slopeland (OOM killer, another process)."""
    import pebble

    return isinstance(exc, pebble.ProcessExpired) and outside_exit(exc.exitcode)


def outside_exit(exitcode: int | None) -> bool:
    """True for the exit status of a worker killed by SIGKILL/SIGTERM (slopeland's own are never reported)."""
    return exitcode is not None and -exitcode in _OUTSIDE_SIGNALS


def exit_text(exitcode: int | None, phase: dict[str, Any] | None = None) -> str:
    """One line for a worker that ended before its item returned, from its exit status (negative: the signal)."""
    if outside_exit(exitcode):
        return f"worker killed from outside ({_signal_text(-exitcode)}: out of memory, or another process)"
    if exitcode is not None and exitcode < 0:
        return _ended(f"crashed ({_signal_text(-exitcode)})", phase)
    return _ended(f"exited with status {exitcode}", phase)


def _signal_text(signum: int) -> str:
    try:
        return f"signal {signum}, {signal.Signals(signum).name}"
    except ValueError:
        return f"signal {signum}, unknown signal"


def _ended(what: str, phase: dict[str, Any] | None) -> str:
    """``worker <what>``, or ``<subject> <what> <when>`` when the worker's marker says what it was doing."""
    if phase and phase.get("subject"):
        return f"{phase['subject']} {what} {phase.get('when') or ''}".rstrip()
    return f"worker {what}"


def describe_exception(exc: BaseException, timeout_s: float | None = None,
                       phase: dict[str, Any] | None = None) -> str:  # fmt: skip
    """One line for an item that did not return: crash (with the signal), exit, time limit, or the exception
    raised; ``phase`` (the item's marker) says what the worker was doing when it died or hung."""
    import pebble

    if isinstance(exc, TimeoutError | concurrent.futures.TimeoutError):
        limit = f" of {timeout_s:g} s" if timeout_s is not None else ""
        text = f"exceeded the time limit{limit} (worker killed)"
        if phase and phase.get("subject"):
            return f"{phase['subject']} timed out {phase.get('when') or ''}: {text}"
        return f"timed out: {text}"
    if isinstance(exc, pebble.ProcessExpired):
        return exit_text(exc.exitcode, phase)
    if type(exc).__name__ == "KilledWorker":
        return f"worker crashed (Dask KilledWorker: {exc})"
    if isinstance(exc, concurrent.futures.CancelledError):
        return "cancelled"
    if isinstance(exc, SlopelandError):  # says what went wrong itself (controller, FMU, scenario)
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


PRELOAD = ("numpy", "fmpy", "fmpy.validation", "lxml.etree", "scipy.ndimage", "slopeland.verification.engine.fly",
           "slopeland.verification.cosim.runner", "slopeland.verification.monitors.requirements")  # fmt: skip
"""Modules the fork server imports once, so every worker (the first of a pool and a replacement after a crash or
kill) flies its first landing without importing anything: the FMPy model-description reader and lxml (the FMU is
read on the first landing), scipy.ndimage (the duration checks' running minimum; 1.1 s to import). Without these
three a fresh worker's first landing took 0.7-1.0 s instead of 0.1 s."""
PLOT_PRELOAD = ("slopeland.verification.reports.plots",)
"""Preloaded too when the workers draw (matplotlib, about 0.7 s): a run with ``--no-plots`` starts without it."""


def worker_context(name: str | None = None, plots: bool = True) -> multiprocessing.context.BaseContext:
    """Start method of worker processes: ``forkserver`` where available (children fork from a clean, single-
    threaded server that has imported :data:`PRELOAD`, and :data:`PLOT_PRELOAD` when ``plots``, never from this
    possibly threaded process), else spawn. A process has one fork server: the first pool's ``plots`` decides
    (a later pool that draws imports matplotlib in each worker, on its first plot)."""
    if name is None:
        name = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(name)
    if name == "forkserver":
        context.set_forkserver_preload(list(PRELOAD + (PLOT_PRELOAD if plots else ())))
    return context


def _vanished(marker: Path) -> bool:
    """True when the worker that started the item of ``marker`` no longer runs."""
    pid = (read_marker(marker) or {}).get("pid")
    return isinstance(pid, int) and not process_alive(pid)


def _outcome(index: int, future: concurrent.futures.Future, marker: Path, timeout_s: float | None) -> Outcome:
    """The outcome of a finished item (a disk-full error in a worker stops the run: it is raised)."""
    try:
        value, elapsed_s = future.result()
    except OutputError:
        raise
    except Exception as exc:
        error = describe_exception(exc, timeout_s, read_marker(marker))
        return Outcome(index, error=error, retry=killed_from_outside(exc))
    finally:
        with contextlib.suppress(OSError):
            marker.unlink()
    if timeout_s is not None and elapsed_s > timeout_s:
        return Outcome(index, error=describe_exception(TimeoutError(), timeout_s))
    return Outcome(index, value)


def supervise(pool: Any, fn: Callable[[Any], Any], items: Iterable[Item], timeout_s: float | None, scratch: str,
              window: int) -> Iterator[Outcome]:  # fmt: skip
    """Run ``fn`` on ``items`` on the pebble ``pool`` (at most ``window`` in flight), each in
    :func:`~slopeland.verification.executors.worker.run_item` with its marker in ``scratch`` and ``timeout_s``
    per landing it flies (:func:`~.base.time_units`); yield the outcomes in completion order."""
    pending: dict[concurrent.futures.Future, tuple[int, Path, float | None]] = {}
    gone: dict[concurrent.futures.Future, int] = {}
    source, numbers, exhausted = iter(items), itertools.count(), False
    while True:
        while not exhausted and len(pending) < window:
            try:
                index, item = next(source)
            except StopIteration:
                exhausted = True
                break
            marker = Path(scratch, f"item-{next(numbers)}")
            limit_s = None if timeout_s is None else timeout_s * time_units(item)
            future = pool.schedule(run_item, args=(fn, item, str(marker), timeout_s), timeout=limit_s)
            pending[future] = (index, marker, limit_s)
        if not pending:
            return
        done, _ = concurrent.futures.wait(pending, timeout=POLL_S, return_when=concurrent.futures.FIRST_COMPLETED)
        for future in sorted(done, key=lambda f: pending[f][0]):
            gone.pop(future, None)
            index, marker, limit_s = pending.pop(future)
            yield _outcome(index, future, marker, limit_s)
        for future, (index, marker, _) in list(pending.items()):
            if not future.done() and _vanished(marker):
                gone[future] = gone.get(future, 0) + 1
                if gone[future] > VANISHED_POLLS:  # the pool reports a non-zero exit itself; exit 0 never
                    future.cancel()
                    del pending[future], gone[future]
                    phase = read_marker(marker)
                    with contextlib.suppress(OSError):
                        marker.unlink()
                    yield Outcome(index, error=_ended("exited with status 0", phase))
