"""The Dask executor: items as Dask tasks, each Dask worker running them in its own supervised child.

Each Dask worker runs the items in a one-process pebble pool (:func:`.supervision.supervise`), so crashes, exits
and time limits are handled as on local processes and the Dask worker itself survives; the scheduler's
``allowed-failures`` is 0 and tasks are submitted with ``retries=0``, so a task that still kills its worker is
not re-run but reported (``KilledWorker``) as errored. A LocalCluster's workers report the temporary folders
they make (their scratch folder, their fork server's ``pymp-*``) and the executor removes them when it closes,
however the workers ended; they die with the run that owns them (:func:`.worker.watch_owner`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from slopeland.errors import ConfigError

from .base import Executor, Item, Outcome
from .local import SerialExecutor
from .supervision import describe_exception, supervise, worker_context
from .worker import new_scratch, start_worker, watch_owner

__all__ = ["DaskExecutor", "check_scheduler_address"]

OWNER_VARIABLE = "SLOPELAND_OWNER_PID"
"""Environment variable of a LocalCluster's workers: the pid of the run that owns the cluster."""

_WORKER_POOL: Any = None
"""The one-process pebble pool of this Dask worker (created on its first item)."""
_WORKER_SCRATCH: str | None = None
"""Its scratch folder (removed when the pool stops or the worker exits)."""


def _worker_pool() -> Any:
    """This Dask worker's one-process pebble pool, started (with its fork server) on first use."""
    global _WORKER_POOL, _WORKER_SCRATCH
    if _WORKER_POOL is None:
        import atexit

        import pebble

        owner = os.environ.get(OWNER_VARIABLE, "")
        if owner.isdigit():  # a worker of our own LocalCluster: it goes when the run that started it goes
            watch_owner(int(owner))
        scratch = new_scratch()
        atexit.register(shutil.rmtree, scratch, True)  # this Dask worker's files, removed when it exits
        _WORKER_SCRATCH = scratch
        _WORKER_POOL = pebble.ProcessPool(max_workers=1, max_tasks=0, initializer=start_worker,
                                          initargs=(scratch, os.getpid()), context=worker_context())  # fmt: skip
        _WORKER_POOL.schedule(os.getpid).result()  # the child is up: the first item does not pay the start-up
    return _WORKER_POOL


def _start_worker_pool() -> list[str]:
    """Start this Dask worker's supervised child; the temporary folders it made (its scratch folder, its fork
    server's ``pymp-*``), which the owner of a LocalCluster removes whatever ends the worker."""
    import multiprocessing.util

    if multiprocessing.current_process().daemon:
        return []
    _worker_pool()
    return [str(_WORKER_SCRATCH), multiprocessing.util.get_temp_dir()]


def _stop_worker_pool() -> None:
    """Stop this Dask worker's pool and remove its scratch folder (a LocalCluster's workers may not run atexit)."""
    global _WORKER_POOL, _WORKER_SCRATCH
    if _WORKER_POOL is not None:
        _WORKER_POOL.stop()
        _WORKER_POOL.join()
        _WORKER_POOL = None
    if _WORKER_SCRATCH is not None:
        shutil.rmtree(_WORKER_SCRATCH, ignore_errors=True)
        _WORKER_SCRATCH = None


def _supervised(fn: Callable[[Any], Any], items: list[Item], timeout_s: float | None,
                isolate: bool = True) -> list[Outcome]:  # fmt: skip
    """Run ``fn`` on a chunk of items inside a Dask worker; one :class:`Outcome` per item.

    Each item runs in the worker's supervised child process (one item at a time, each with its own time limit).
    A daemonic worker process cannot have children (Dask's default for workers it starts with a nanny, unless
    ``distributed.worker.daemon`` is false), or with ``isolate`` false, the items run in the worker itself,
    without a time limit, and a crash kills the worker (reported by the client as KilledWorker).
    """
    if not isolate or multiprocessing.current_process().daemon:
        return list(SerialExecutor(scratch=False).run(fn, items))
    pool = _worker_pool()
    return list(supervise(pool, fn, items, timeout_s, str(_WORKER_SCRATCH), window=len(items)))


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
        import uuid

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
        self._scratch = new_scratch()
        settings["temporary-directory"] = self._scratch  # a LocalCluster's dask-scratch-space, removed at close
        self._config = dask.config.set(settings)
        self._cluster = None
        self._leftovers: list[str] = []
        """Temporary folders our LocalCluster's workers made (removed at close, however the workers ended)."""
        try:
            if address:
                self._client = Client(check_scheduler_address(address), timeout="20s")
            else:
                self._cluster = LocalCluster(
                    n_workers=max(1, local_workers or os.cpu_count() or 1),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",  # any free port: never collide with another cluster
                    silence_logs=logging.ERROR,
                    env={OWNER_VARIABLE: str(os.getpid())},  # the workers go with this process
                )
                self._client = Client(self._cluster)
        except (OSError, ValueError, TypeError) as exc:
            self._config.__exit__(None, None, None)
            shutil.rmtree(self._scratch, ignore_errors=True)
            raise ConfigError(f"cannot connect to the Dask scheduler {address}: {exc}") from None
        self.workers = max(1, sum(self._client.nthreads().values()))
        if isolate:  # start every worker's supervised child now, in parallel, not on its first item
            made = self._client.run(_start_worker_pool)
            if self._cluster is not None:  # our own workers, on this machine: their folders are ours to remove
                import multiprocessing.util

                own = multiprocessing.util.get_temp_dir()  # a spawned worker may share this process's: not theirs
                self._leftovers = sorted({f for folders in made.values() for f in folders} - {own})
        self._token = uuid.uuid4().hex[:8]
        self._runs = 0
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
        self._runs += 1
        run = self._runs  # in every key: a later run's chunk starting at the same index is another task (a key
        # of an earlier run, released but not yet forgotten by the scheduler, would give that run's result)

        def submit_next() -> None:
            chunk = list(itertools.islice(source, self.chunk))
            if not chunk:
                return
            key = f"slopeland-{self._token}-{run}-{chunk[0][0]}"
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
                results = [Outcome(index, error=describe_exception(exc, self.timeout_s)) for index in indices]
            future.release()
            submit_next()
            yield from results

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if self._cluster is not None and self.isolate:  # our own workers: leave nothing in TMPDIR
                with contextlib.suppress(Exception):
                    self._client.run(_stop_worker_pool)
            self._client.close()
            if self._cluster is not None:
                self._cluster.close()
        finally:
            self._config.__exit__(None, None, None)
            for folder in [self._scratch, *self._leftovers]:  # also when the workers were killed before cleaning
                shutil.rmtree(folder, ignore_errors=True)


_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def check_scheduler_address(address: str) -> str:
    """A Dask scheduler address ``[tcp://]HOST:PORT`` (also tls, ws, wss, ucx); raise ConfigError otherwise."""
    text = address if "://" in address else f"tcp://{address}"
    problem = ""
    try:
        import urllib.parse

        parts = urllib.parse.urlsplit(text)
        port = parts.port
    except ValueError as exc:
        parts, port, problem = None, None, str(exc)
    if parts is not None and parts.scheme not in _SCHEMES:
        problem = f"unknown protocol {parts.scheme!r} (use {', '.join(_SCHEMES)})"
    elif parts is not None and (not parts.hostname or port is None or parts.path not in ("", "/") or parts.query):
        problem = "expected PROTOCOL://HOST:PORT"
    if problem:
        raise ConfigError(f"--scheduler: {address!r} is not a Dask scheduler address: {problem} (e.g. tcp://host:8786)")
    return text
