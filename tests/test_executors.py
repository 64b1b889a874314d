"""Executors: every item yields one outcome; crashes, hangs and exceptions fail their own item only."""

from __future__ import annotations

import os
import signal
import sys
import time

import cloudpickle
import pytest

from slopeland.errors import ConfigError
from slopeland.verification.executors import (
    DaskExecutor,
    Interrupted,
    PebbleExecutor,
    SerialExecutor,
    check_scheduler_address,
    make_executor,
    scratch_folder,
    stop_on_signals,
)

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
    if item == "oom":  # what the out-of-memory killer does
        os.kill(os.getpid(), signal.SIGKILL)
    if item == "scratch":
        return scratch_folder()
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


HANG_GUARD_S = 120.0
"""How long the pool with a hanging item may take to return: a pool that waits for the hang never returns (the
test fails), not a timing oracle (its time limit is 1 s)."""


def test_process_pool_contains_crashes_hangs_and_exceptions():
    import threading

    got: dict = {}
    flight = threading.Thread(target=lambda: got.update(outcomes(PebbleExecutor(2, timeout_s=1.0), ITEMS)), daemon=True)
    flight.start()
    flight.join(HANG_GUARD_S)  # the hang costs its time limit, not the pool: the pool returns
    assert not flight.is_alive(), f"the pool did not return within {HANG_GUARD_S} s"
    assert got == EXPECTED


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


def test_dask_runs_of_one_executor_at_the_same_indices_get_their_own_results():
    """Each run's chunks are new tasks: a run of four items right after a run of one (falsify's replay, then its
    noise re-check) once got the earlier run's one outcome for its first chunk, whose key named the same first
    index, and lost the other three."""
    with DaskExecutor(local_workers=1) as executor:
        for value in range(2, 5):  # (the earlier keys failed the first round every time)
            assert [o.value for o in executor.run(job, [(0, value)])] == [value * value]
            got = {o.index: o.value for o in executor.run(job, enumerate(range(value, value + 4)))}
            assert got == {i: (value + i) ** 2 for i in range(4)}, value


def test_make_executor_refuses_two_choices():
    with pytest.raises(ValueError, match="choose one of"):
        make_executor(serial=True, dask_local=2)


def test_a_worker_killed_from_outside_is_marked_for_a_retry_and_a_crash_is_not():
    with PebbleExecutor(1, timeout_s=30.0) as pool:
        got = {o.index: o for o in pool.run(job, enumerate(["oom", "segv", 3]))}
    assert got[0].error == "worker killed from outside (signal 9, SIGKILL: out of memory, or another process)"
    assert got[0].retry and not got[1].retry and not got[2].retry and got[2].value == 9


def test_workers_share_a_scratch_folder_removed_at_close():
    with PebbleExecutor(2) as pool:
        folders = {o.value for o in pool.run(job, enumerate(["scratch"] * 4))}
    (folder,) = folders
    assert os.path.basename(folder).startswith("slopeland-run-") and not os.path.exists(folder)
    with SerialExecutor() as serial:
        ((_, folder),) = [(o.index, o.value) for o in serial.run(job, [(0, "scratch")])]
        assert os.path.isdir(folder) and scratch_folder() is None  # only while an item runs
    assert not os.path.exists(folder)


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_sigint_and_sigterm_raise_interrupted_inside_and_not_after(signum, code):
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Interrupted) as caught, stop_on_signals():
        os.kill(os.getpid(), signum)
        time.sleep(5)  # pragma: no cover (the handler raises first)
    assert caught.value.exit_code == code and caught.value.signal_name == signal.Signals(signum).name
    assert isinstance(caught.value, KeyboardInterrupt) and not isinstance(caught.value, Exception)
    assert signal.getsignal(signal.SIGTERM) is before


@pytest.mark.parametrize(
    ("address", "expected"),
    [("tcp://10.0.0.5:8786", "tcp://10.0.0.5:8786"), ("sched:8786", "tcp://sched:8786"), ("tls://[::1]:1", None)],
)
def test_scheduler_addresses_that_dask_understands_pass(address, expected):
    assert check_scheduler_address(address) == (expected or address)


@pytest.mark.parametrize(
    ("address", "problem"),
    [
        ("tcp://host", "expected PROTOCOL://HOST:PORT"),
        ("host:99999", "Port out of range"),
        ("host:port", "Port could not be cast"),
        ("http://host:80", "unknown protocol 'http'"),
        ("tcp://host:1/path", "expected PROTOCOL://HOST:PORT"),
        ("tcp://:8786", "expected PROTOCOL://HOST:PORT"),
    ],
)
def test_malformed_scheduler_addresses_are_one_error(address, problem):
    with pytest.raises(ConfigError, match=rf"^--scheduler: '{address}' is not a Dask scheduler address: .*{problem}"):
        check_scheduler_address(address)


INTERRUPTED_START = """
import os, signal, sys, threading, time
from slopeland.verification.executors import Interrupted, PebbleExecutor, stop_on_signals

threading.Timer(float(sys.argv[1]), os.kill, (os.getpid(), signal.SIGINT)).start()  # while the fork server starts
try:
    with stop_on_signals(), PebbleExecutor(1) as pool:
        list(pool.run(time.sleep, [(0, 60)]))
except Interrupted as exc:
    print(exc.exit_code)
"""


@pytest.mark.parametrize("delay_s", [0.05, 0.4])
def test_an_interrupt_while_workers_start_waits_for_them_and_leaves_nothing(delay_s):
    import subprocess

    proc = subprocess.run([sys.executable, "-c", INTERRUPTED_START, str(delay_s)], capture_output=True, text=True,
                          timeout=60, check=False)  # fmt: skip
    assert proc.stdout.strip() == "130" and proc.stderr == "", proc.stderr
