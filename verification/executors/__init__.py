"""Executors behind one interface: run a function over indexed items and yield each outcome as it finishes.

- :class:`SerialExecutor`: in this process, in index order. **Not crash-safe**: a segfaulting or hung FMU takes
  the whole program with it, and there is no time limit. For debugging and tiny runs.
- :class:`PebbleExecutor` (default): supervised worker processes (``pebble.ProcessPool``, forkserver context,
  workers live for the whole run so each extracts and instantiates its FMU once). A worker that dies (segfault,
  abort, any exit status, 0 included) fails only its own item, "worker crashed (signal 11, SIGSEGV)", "worker
  exited with status 0", and is replaced; an item running past the time limit has its worker killed and is
  reported as timed out (workers take SIGTERM's default action, so a hung ctypes call, which never returns to
  run a Python signal handler, dies at once). While a user's controller code runs, the worker notes what it
  does, so the reason says it: "controller 'm:C' exited with status 0 during construction". A plain
  ``ProcessPoolExecutor`` would instead break every in-flight future on one crash. Workers die with their
  parent (``PR_SET_PDEATHSIG``), also when it is SIGKILLed.
- :class:`DaskExecutor`: a Dask distributed cluster (``Client(address)`` or a ``LocalCluster`` of single-threaded
  worker processes), items sent in small chunks per task, each Dask worker running them in its own supervised
  child (:mod:`.dask`).

A single call (``slopeland run``'s landing, the plant probe, a user's controller made in the preflight) runs in
one supervised child with the same guarantees and messages, without a pool: :func:`supervise_one` (:mod:`.child`).

Every executor yields :class:`Outcome` objects (``index``, ``value`` or ``error``) in completion order; the
values themselves do not depend on the executor (the function is the same pure function of its item). An item
whose worker was killed from outside (SIGKILL or SIGTERM that slopeland did not send: the out-of-memory killer,
another user's ``kill``) has ``retry`` set: it says nothing about the item, and ``campaign --resume`` runs it again.
A full disk while an item writes its outputs (:class:`~slopeland.errors.OutputError`) is not the item's
failure: it stops the run.

Scratch: each executor creates one folder in TMPDIR (``slopeland-run-*``) that its workers share for files made
once per run (:func:`scratch_folder`: the extracted FMU; the items' markers), and removes it when it closes.

Interrupts: inside :func:`stop_on_signals`, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread
(wherever it waits for workers); leaving an executor's ``with`` block stops its workers, and the command writes
what finished, marked partial, then exits 130 (SIGINT) or 143 (SIGTERM). Pool workers ignore SIGINT (a Ctrl-C
reaches the whole process group; only the main process decides).
"""

from __future__ import annotations

from slopeland.errors import ConfigError

from .base import DEFAULT_TIME_LIMIT_S, Executor, Item, Outcome
from .child import supervise_one
from .dask import DaskExecutor, check_scheduler_address
from .interrupts import Interrupted, pause_at, signals_deferred, stop_on_signals
from .local import PebbleExecutor, SerialExecutor
from .supervision import describe_exception, killed_from_outside, worker_context
from .worker import landing_time_limit_s, mark_phase, scratch_folder

__all__ = [
    "DEFAULT_TIME_LIMIT_S",
    "DaskExecutor",
    "Executor",
    "Interrupted",
    "Item",
    "Outcome",
    "PebbleExecutor",
    "SerialExecutor",
    "check_scheduler_address",
    "describe_exception",
    "killed_from_outside",
    "landing_time_limit_s",
    "make_executor",
    "mark_phase",
    "pause_at",
    "scratch_folder",
    "signals_deferred",
    "stop_on_signals",
    "supervise_one",
    "worker_context",
]


def make_executor(*, jobs: int | None = None, scheduler: str | None = None, dask_local: int | None = None,
                  serial: bool = False, timeout_s: float | None = None, plots: bool = True) -> Executor:  # fmt: skip
    """The executor a command asked for: ``serial``, a Dask cluster (``scheduler`` / ``dask_local``), or processes
    (``plots``: their workers will draw)."""
    if sum(bool(x) for x in (serial, scheduler, dask_local)) > 1:
        raise ConfigError("choose one of --serial, --scheduler and --dask-local")
    if serial:
        return SerialExecutor()
    if scheduler or dask_local:
        return DaskExecutor(scheduler, dask_local, timeout_s)
    return PebbleExecutor(jobs or None, timeout_s, plots=plots)
