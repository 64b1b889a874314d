"""Executors: every item yields one outcome; crashes, hangs and exceptions fail their own item only."""

from __future__ import annotations

import os
import signal
import sys
import time

import cloudpickle
import pytest

from slopeland.verification.executors import DaskExecutor, PebbleExecutor, SerialExecutor, make_executor

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # Dask workers cannot import this test module


def job(item):
    """'segv' and 'abort' kill the worker, 'hang' never returns, 'raise' raises; anything else is squared."""
    if item == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
    if item == "abort":
        os.abort()
    if item == "hang":
        while True:
            time.sleep(0.01)
    if item == "raise":
        raise ValueError("bad item")
    return item * item


ITEMS = [3, "segv", 4, "hang", 5, "abort", 6, "raise", 7]
EXPECTED = {
    0: (9, None),
    1: (None, "worker crashed (signal 11, SIGSEGV)"),
    2: (16, None),
    3: (None, "timed out: exceeded the time limit of 1 s (worker killed)"),
    4: (25, None),
    5: (None, "worker crashed (signal 6, SIGABRT)"),
    6: (36, None),
    7: (None, "ValueError: bad item"),
    8: (49, None),
}


def outcomes(executor, items):
    with executor:
        return {o.index: (o.value, o.error) for o in executor.run(job, enumerate(items))}


def test_process_pool_contains_crashes_hangs_and_exceptions():
    start = time.perf_counter()
    assert outcomes(PebbleExecutor(2, timeout_s=1.0), ITEMS) == EXPECTED
    assert time.perf_counter() - start < 8.0  # the hang costs its time limit, not the pool


def test_serial_turns_exceptions_into_outcomes():
    items = [3, "raise", 4]
    assert outcomes(SerialExecutor(), items) == {0: (9, None), 1: (None, "ValueError: bad item"), 2: (16, None)}


def test_dask_records_a_task_that_kills_its_worker_once_as_errored():
    # isolate=False: the item runs inside the Dask worker, so SIGSEGV kills it; allowed-failures = 0 means the
    # scheduler gives up on that task at once (no retry on another worker) and the rest of the items complete
    items = [3, "segv", 4, 5]
    got = outcomes(DaskExecutor(local_workers=1, isolate=False), items)
    assert {k: v for k, v in got.items() if k != 1} == {0: (9, None), 2: (16, None), 3: (25, None)}
    assert got[1][0] is None and got[1][1].startswith("worker crashed (Dask KilledWorker")


def test_make_executor_refuses_two_choices():
    with pytest.raises(ValueError, match="choose one of"):
        make_executor(serial=True, dask_local=2)
