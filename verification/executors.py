"""Executors behind one interface: run a function over indexed items and yield each outcome as it finishes.

- :class:`SerialExecutor`: in this process, in index order. **Not crash-safe**: a segfaulting or hung FMU takes
  the whole program with it, and there is no time limit. For debugging and tiny runs.
- :class:`PebbleExecutor` (default): supervised worker processes (``pebble.ProcessPool``, forkserver context,
  workers live for the whole run so each extracts and instantiates its FMU once). A worker that dies (segfault,
  abort) fails only its own item, "worker crashed (signal 11, SIGSEGV)", and is replaced; an item running past
  the time limit has its worker killed and is reported as timed out (workers take SIGTERM's default action, so
  a hung ctypes call, which never returns to run a Python signal handler, dies at once). A plain
  ``ProcessPoolExecutor`` would instead break every in-flight future on one crash.
- :class:`DaskExecutor`: a Dask distributed cluster (``Client(address)`` or a ``LocalCluster`` of single-threaded
  worker processes), items sent in small chunks per task. Each Dask worker runs the items in its own
  one-process pebble pool, so crashes and time
  limits are handled the same way and the Dask worker itself survives; the scheduler's ``allowed-failures`` is
  set to 0 and tasks are submitted with ``retries=0`` so a task that still kills its worker is not re-run but
  reported (``KilledWorker``) as errored.

Every executor yields :class:`Outcome` objects (``index``, ``value`` or ``error``) in completion order; the
values themselves do not depend on the executor (the function is the same pure function of its item).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import signal
import uuid
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from slopeland.errors import ConfigError

__all__ = ["DaskExecutor", "Executor", "Outcome", "PebbleExecutor", "SerialExecutor", "make_executor"]

Item = tuple[int, Any]
"""An item to run: its index and the (picklable) argument of the function."""


@dataclass(frozen=True)
class Outcome:
    """The result of one item: ``value`` when the function returned, else ``error`` (a one-line reason)."""

    index: int
    value: Any = None
    error: str | None = None


def describe_exception(exc: BaseException, timeout_s: float | None = None) -> str:
    """One line for an item that did not return: crash (with the signal), time limit, or the exception raised."""
    import pebble

    if isinstance(exc, TimeoutError | concurrent.futures.TimeoutError):
        limit = f" of {timeout_s:g} s" if timeout_s is not None else ""
        return f"timed out: exceeded the time limit{limit} (worker killed)"
    if isinstance(exc, pebble.ProcessExpired):
        code = exc.exitcode
        if code is not None and code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = "unknown signal"
            return f"worker crashed (signal {-code}, {name})"
        return f"worker crashed (exit code {code})"
    if type(exc).__name__ == "KilledWorker":
        return f"worker crashed (Dask KilledWorker: {exc})"
    if isinstance(exc, concurrent.futures.CancelledError):
        return "cancelled"
    return f"{type(exc).__name__}: {exc}"


PRELOAD = ("numpy", "fmpy", "slopeland.verification.campaign.worker", "slopeland.verification.cosim.runner",
           "slopeland.verification.monitors.requirements", "slopeland.verification.pipeline",
           "slopeland.verification.reports.plots")  # fmt: skip
"""Modules the fork server imports once, so a replacement worker (after a crash or kill) starts in milliseconds
(matplotlib included: the workers draw the scenario plots)."""


def worker_context(name: str | None = None) -> multiprocessing.context.BaseContext:
    """Start method of worker processes: ``forkserver`` where available (children fork from a clean, single-
    threaded server that has imported :data:`PRELOAD`, never from this possibly threaded process), else spawn."""
    if name is None:
        name = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(name)
    if name == "forkserver":
        context.set_forkserver_preload(list(PRELOAD))
    return context


class Executor:
    """Run ``fn(item)`` for each item; :meth:`run` yields an :class:`Outcome` per item as it finishes."""

    name = "executor"
    crash_safe = True
    workers = 1

    def run(self, fn: Callable[[Any], Any], items: Iterable[Item]) -> Iterator[Outcome]:
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers (idempotent)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """In this process, one item after another. Not crash-safe and no time limit (see the module docstring)."""

    name = "serial"
    crash_safe = False

    def run(self, fn: Callable[[Any], Any], items: Iterable[Item]) -> Iterator[Outcome]:
        for index, item in items:
            try:
                value = fn(item)
            except Exception as exc:  # an item's failure is its outcome, never the run's
                yield Outcome(index, error=describe_exception(exc))
            else:
                yield Outcome(index, value)


def _killable(fn: Callable[[Any], Any], item: Any) -> Any:
    """Run ``fn(item)`` in a pool worker whose SIGTERM takes effect at once, even inside a hung C call.

    pebble's workers handle SIGTERM in Python (clean exit), which a thread stuck in an FMU never runs, so a
    timed-out item would cost pebble's 3 s grace before SIGKILL, during which its pool manager waits. Our
    workers hold nothing that needs a clean exit (results travel only when an item returns).
    """
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    return fn(item)


class PebbleExecutor(Executor):
    """Supervised local worker processes with a per-item time limit (``timeout_s``, None = none)."""

    name = "processes"

    def __init__(self, workers: int | None = None, timeout_s: float | None = None,
                 context: str | None = None) -> None:  # fmt: skip
        import pebble

        self.workers = max(1, workers or os.cpu_count() or 1)
        self.timeout_s = timeout_s
        self._pool = pebble.ProcessPool(max_workers=self.workers, max_tasks=0, context=worker_context(context))
        self._closed = False

    def run(self, fn: Callable[[Any], Any], items: Iterable[Item]) -> Iterator[Outcome]:
        window = 4 * self.workers  # items in flight: enough to keep workers busy, little lost work on a kill
        pending: dict[concurrent.futures.Future, int] = {}
        source = iter(items)
        exhausted = False
        while True:
            while not exhausted and len(pending) < window:
                try:
                    index, item = next(source)
                except StopIteration:
                    exhausted = True
                    break
                pending[self._pool.schedule(_killable, args=(fn, item), timeout=self.timeout_s)] = index
            if not pending:
                return
            done, _ = concurrent.futures.wait(pending, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in sorted(done, key=pending.__getitem__):
                index = pending.pop(future)
                try:
                    yield Outcome(index, future.result())
                except Exception as exc:
                    yield Outcome(index, error=describe_exception(exc, self.timeout_s))

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._pool.stop()
            self._pool.join()


# ------------------------------------------------------------------------------------------------- Dask
_WORKER_POOL: Any = None
"""The one-process pebble pool of this Dask worker (created on its first item)."""


def _worker_pool() -> Any:
    """This Dask worker's one-process pebble pool, started (with its fork server) on first use."""
    global _WORKER_POOL
    if _WORKER_POOL is None:
        import pebble

        _WORKER_POOL = pebble.ProcessPool(max_workers=1, max_tasks=0, context=worker_context())
        _WORKER_POOL.schedule(os.getpid).result()  # the child is up: the first item does not pay the start-up
    return _WORKER_POOL


def _start_worker_pool() -> None:
    if not multiprocessing.current_process().daemon:
        _worker_pool()


def _supervised(fn: Callable[[Any], Any], items: list[Item], timeout_s: float | None,
                isolate: bool = True) -> list[tuple[int, str, Any]]:  # fmt: skip
    """Run ``fn`` on a chunk of items inside a Dask worker; ``(index, "ok", value)`` or ``(index, "error", reason)``.

    Each item runs in the worker's supervised child process (one item at a time, each with its own time limit).
    A daemonic worker process cannot have children (Dask's default for workers it starts with a nanny, unless
    ``distributed.worker.daemon`` is false), or with ``isolate`` false, the items run in the worker itself,
    without a time limit, and a crash kills the worker (reported by the client as KilledWorker).
    """
    out: list[tuple[int, str, Any]] = []
    if not isolate or multiprocessing.current_process().daemon:
        for index, item in items:
            try:
                out.append((index, "ok", fn(item)))
            except Exception as exc:
                out.append((index, "error", describe_exception(exc)))
        return out
    pool = _worker_pool()
    futures = [(index, pool.schedule(_killable, args=(fn, item), timeout=timeout_s)) for index, item in items]
    for index, future in futures:
        try:
            out.append((index, "ok", future.result()))
        except Exception as exc:
            out.append((index, "error", describe_exception(exc, timeout_s)))
    return out


class DaskExecutor(Executor):
    """Items as Dask tasks: on the cluster at ``address`` (``tcp://HOST:PORT``), or on a new ``LocalCluster``.

    ``local_workers``: size of the LocalCluster (one single-threaded worker process each) when no address is
    given. ``isolate`` (default): each Dask worker runs the items in a supervised child (crash containment and
    the time limit); without it items run in the Dask worker itself and a crash surfaces as KilledWorker.
    ``chunk``: items per Dask task (isolated mode), which amortises the scheduler's per-task cost; results
    still arrive per chunk, in completion order.
    With an external cluster, the workers must import the same slopeland and see the same FMU and requirement
    paths, the scheduler should run with ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=0`` and the workers
    with ``DASK_DISTRIBUTED__WORKER__DAEMON=False`` (see docs/campaigns.md).
    """

    name = "dask"

    def __init__(self, address: str | None = None, local_workers: int | None = None,
                 timeout_s: float | None = None, isolate: bool = True, chunk: int = 4) -> None:  # fmt: skip
        import logging

        import dask
        from distributed import Client, LocalCluster

        self.timeout_s = timeout_s
        self.isolate = isolate
        self.chunk = max(1, chunk) if isolate else 1  # unsupervised, a crash would fail its whole chunk
        # allowed-failures 0: a task that killed its worker is not re-run on another one
        # (the workers' statistical profiler is switched off: it samples every 10 ms, CPU the landings need)
        settings: dict[str, Any] = {
            "distributed.scheduler.allowed-failures": 0,
            "distributed.worker.profile.enabled": False,
        }
        if isolate:
            settings["distributed.worker.daemon"] = False  # a worker may then start its supervised child
        else:  # a worker holds only the task it runs, so a dying worker takes no queued task down with it
            settings["distributed.scheduler.worker-saturation"] = 1.0
        self._config = dask.config.set(settings)
        self._cluster = None
        try:
            if address:
                self._client = Client(address, timeout="20s")
            else:
                self._cluster = LocalCluster(
                    n_workers=max(1, local_workers or os.cpu_count() or 1),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",  # any free port: never collide with another cluster
                    silence_logs=logging.ERROR,
                )
                self._client = Client(self._cluster)
        except OSError as exc:
            self._config.__exit__(None, None, None)
            raise ConfigError(f"cannot connect to the Dask scheduler {address}: {exc}") from None
        self.workers = max(1, sum(self._client.nthreads().values()))
        if isolate:  # start every worker's supervised child now, in parallel, not on its first item
            self._client.run(_start_worker_pool)
        self._token = uuid.uuid4().hex[:8]
        self._closed = False

    @property
    def address(self) -> str:
        return self._client.scheduler.address

    def run(self, fn: Callable[[Any], Any], items: Iterable[Item]) -> Iterator[Outcome]:
        import itertools

        from distributed import as_completed

        source = iter(items)
        chunks: dict[str, list[int]] = {}
        queue = as_completed()

        def submit_next() -> None:
            chunk = list(itertools.islice(source, self.chunk))
            if not chunk:
                return
            key = f"slopeland-{self._token}-{chunk[0][0]}"
            future = self._client.submit(
                _supervised, fn, chunk, self.timeout_s, self.isolate, key=key, retries=0, pure=False
            )
            chunks[future.key] = [index for index, _ in chunk]
            queue.add(future)

        # chunks in flight: one running and one waiting per worker; unsupervised, only the running one, so a
        # worker that dies takes no other item with it
        for _ in range(2 * self.workers if self.isolate else self.workers):
            submit_next()
        for future in queue:
            indices = chunks.pop(future.key)
            try:
                results = future.result()
            except Exception as exc:  # the task itself failed: its worker died (KilledWorker)
                results = [(index, "error", describe_exception(exc, self.timeout_s)) for index in indices]
            future.release()
            submit_next()
            for index, status, value in results:
                yield Outcome(index, value) if status == "ok" else Outcome(index, error=value)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._client.close()
            if self._cluster is not None:
                self._cluster.close()
        finally:
            self._config.__exit__(None, None, None)


def make_executor(*, jobs: int | None = None, scheduler: str | None = None, dask_local: int | None = None,
                  serial: bool = False, timeout_s: float | None = None) -> Executor:  # fmt: skip
    """The executor a command asked for: ``serial``, a Dask cluster (``scheduler`` / ``dask_local``), or processes."""
    if sum(bool(x) for x in (serial, scheduler, dask_local)) > 1:
        raise ConfigError("choose one of --serial, --scheduler and --dask-local")
    if serial:
        return SerialExecutor()
    if scheduler or dask_local:
        return DaskExecutor(scheduler, dask_local, timeout_s)
    return PebbleExecutor(jobs or None, timeout_s)
