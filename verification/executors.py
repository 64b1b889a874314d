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
values themselves do not depend on the executor (the function is the same pure function of its item). An item
whose worker was killed from outside (SIGKILL or SIGTERM that slopeland did not send: the out-of-memory killer,
another user's ``kill``) has ``retry`` set: it says nothing about the item, and ``campaign --resume`` runs it again.

Scratch: each executor creates one folder in TMPDIR (``slopeland-run-*``) that its workers share for files made
once per run (:func:`scratch_folder`: the extracted FMU), and removes it when it closes.

Interrupts: inside :func:`stop_on_signals`, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread
(wherever it waits for workers); leaving an executor's ``with`` block stops its workers, and the command writes
what finished, marked partial, then exits 130 (SIGINT) or 143 (SIGTERM). Pool workers ignore SIGINT (a Ctrl-C
reaches the whole process group; only the main process decides).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import shutil
import signal
import tempfile
import threading
import urllib.parse
import uuid
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from slopeland.errors import ConfigError, SlopelandError

__all__ = [
    "DEFAULT_TIME_LIMIT_S",
    "DaskExecutor",
    "Executor",
    "Interrupted",
    "Outcome",
    "PebbleExecutor",
    "SerialExecutor",
    "check_scheduler_address",
    "make_executor",
    "scratch_folder",
    "stop_on_signals",
]

DEFAULT_TIME_LIMIT_S = 300.0
"""Wall-clock limit per scenario of ``run``, ``verify`` and ``paper`` [s] (``--timeout`` changes it)."""

Item = tuple[int, Any]
"""An item to run: its index and the (picklable) argument of the function."""


@dataclass(frozen=True)
class Outcome:
    """The result of one item: ``value`` when the function returned, else ``error`` (a one-line reason)."""

    index: int
    value: Any = None
    error: str | None = None
    retry: bool = False
    """The worker was killed from outside (not the item's fault): worth running again."""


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
def _signals_deferred() -> Iterator[None]:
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


_OUTSIDE_SIGNALS = (signal.SIGKILL, signal.SIGTERM)
"""Signals a worker dies of when killed from outside: slopeland's own SIGTERMs (time limit, stop) are never
reported as a crash (a time limit is a timeout; after a stop, outcomes are no longer read)."""


def killed_from_outside(exc: BaseException) -> bool:
    """True when a worker died of SIGKILL/SIGTERM it was not sent by slopeland (OOM killer, another process)."""
    import pebble

    return isinstance(exc, pebble.ProcessExpired) and exc.exitcode is not None and -exc.exitcode in _OUTSIDE_SIGNALS


def _signal_text(signum: int) -> str:
    try:
        return f"signal {signum}, {signal.Signals(signum).name}"
    except ValueError:
        return f"signal {signum}, unknown signal"


def describe_exception(exc: BaseException, timeout_s: float | None = None) -> str:
    """One line for an item that did not return: crash (with the signal), time limit, or the exception raised."""
    import pebble

    if isinstance(exc, TimeoutError | concurrent.futures.TimeoutError):
        limit = f" of {timeout_s:g} s" if timeout_s is not None else ""
        return f"timed out: exceeded the time limit{limit} (worker killed)"
    if killed_from_outside(exc):
        return f"worker killed from outside ({_signal_text(-exc.exitcode)}: out of memory, or another process)"
    if isinstance(exc, pebble.ProcessExpired):
        code = exc.exitcode
        if code is not None and code < 0:
            return f"worker crashed ({_signal_text(-code)})"
        return f"worker crashed (exit code {code})"
    if type(exc).__name__ == "KilledWorker":
        return f"worker crashed (Dask KilledWorker: {exc})"
    if isinstance(exc, concurrent.futures.CancelledError):
        return "cancelled"
    if isinstance(exc, SlopelandError):  # says what went wrong itself (controller, FMU, scenario)
        return str(exc)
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


_SCRATCH: list[str] = []
"""The scratch folder of the executor whose item this process runs (set in each worker at its start)."""


def scratch_folder() -> str | None:
    """The folder the workers of the current executor share for files made once per run (extracted FMUs).

    Each executor creates one in TMPDIR (``slopeland-run-*``) and removes it when it closes; None outside one.
    """
    return _SCRATCH[-1] if _SCRATCH else None


def _use_scratch(folder: str) -> None:
    """Worker initializer: this process's items share ``folder``."""
    _SCRATCH[:] = [folder]


def _new_scratch() -> str:
    return tempfile.mkdtemp(prefix="slopeland-run-")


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

    def __init__(self) -> None:
        self._scratch: str | None = None

    def run(self, fn: Callable[[Any], Any], items: Iterable[Item]) -> Iterator[Outcome]:
        if self._scratch is None:
            self._scratch = _new_scratch()
        for index, item in items:
            _SCRATCH.append(self._scratch)
            try:
                outcome = Outcome(index, fn(item))
            except Exception as exc:  # an item's failure is its outcome, never the run's
                outcome = Outcome(index, error=describe_exception(exc))
            finally:
                _SCRATCH.pop()
            yield outcome

    def close(self) -> None:
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)


def _killable(fn: Callable[[Any], Any], item: Any) -> Any:
    """Run ``fn(item)`` in a pool worker whose SIGTERM takes effect at once, even inside a hung C call.

    pebble's workers handle SIGTERM in Python (clean exit), which a thread stuck in an FMU never runs, so a
    timed-out item would cost pebble's 3 s grace before SIGKILL, during which its pool manager waits. Our
    workers hold nothing that needs a clean exit (results travel only when an item returns).
    """
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # pebble's workers ignore it too; only the main process decides
    return fn(item)


def _failed(index: int, exc: BaseException, timeout_s: float | None) -> Outcome:
    return Outcome(index, error=describe_exception(exc, timeout_s), retry=killed_from_outside(exc))


class PebbleExecutor(Executor):
    """Supervised local worker processes with a per-item time limit (``timeout_s``, None = none)."""

    name = "processes"

    def __init__(self, workers: int | None = None, timeout_s: float | None = None,
                 context: str | None = None) -> None:  # fmt: skip
        import pebble

        self.workers = max(1, workers or os.cpu_count() or 1)
        self.timeout_s = timeout_s
        self._closed = False
        try:
            with _signals_deferred():  # scratch folder and workers exist completely, or not at all
                self._scratch = _new_scratch()
                self._pool = pebble.ProcessPool(max_workers=self.workers, max_tasks=0, initializer=_use_scratch,
                                                initargs=(self._scratch,), context=worker_context(context))  # fmt: skip
                self._pool.schedule(os.getpid)  # starts every worker now
        except BaseException:  # the deferred interrupt: nothing may outlive this executor
            self.close()
            raise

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
                    yield _failed(index, exc, self.timeout_s)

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


# ------------------------------------------------------------------------------------------------- Dask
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

        scratch = _new_scratch()
        atexit.register(shutil.rmtree, scratch, True)  # this Dask worker's files, removed when it exits
        _WORKER_SCRATCH = scratch
        _WORKER_POOL = pebble.ProcessPool(max_workers=1, max_tasks=0, initializer=_use_scratch,
                                          initargs=(scratch,), context=worker_context())  # fmt: skip
        _WORKER_POOL.schedule(os.getpid).result()  # the child is up: the first item does not pay the start-up
    return _WORKER_POOL


def _start_worker_pool() -> None:
    if not multiprocessing.current_process().daemon:
        _worker_pool()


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
    out: list[Outcome] = []
    if not isolate or multiprocessing.current_process().daemon:
        for index, item in items:
            try:
                out.append(Outcome(index, fn(item)))
            except Exception as exc:
                out.append(Outcome(index, error=describe_exception(exc)))
        return out
    pool = _worker_pool()
    futures = [(index, pool.schedule(_killable, args=(fn, item), timeout=timeout_s)) for index, item in items]
    for index, future in futures:
        try:
            out.append(Outcome(index, future.result()))
        except Exception as exc:
            out.append(_failed(index, exc, timeout_s))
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
        self._scratch = _new_scratch()
        settings["temporary-directory"] = self._scratch  # a LocalCluster's dask-scratch-space, removed at close
        self._config = dask.config.set(settings)
        self._cluster = None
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
                )
                self._client = Client(self._cluster)
        except (OSError, ValueError, TypeError) as exc:
            self._config.__exit__(None, None, None)
            shutil.rmtree(self._scratch, ignore_errors=True)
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
            shutil.rmtree(self._scratch, ignore_errors=True)


_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def check_scheduler_address(address: str) -> str:
    """A Dask scheduler address ``[tcp://]HOST:PORT`` (also tls, ws, wss, ucx); raise ConfigError otherwise."""
    text = address if "://" in address else f"tcp://{address}"
    problem = ""
    try:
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
