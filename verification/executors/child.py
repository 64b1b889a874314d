"""One supervised child process for one function call: :func:`supervise_one`, the one supervision helper of a
single flight or probe (``slopeland run``'s landing, the plant probe, a user's controller made in the preflight).

The child is a fork of this process (everything it needs is already imported; no fork server, no pool): it
starts like a pool worker (:func:`~.worker.start_worker`: dies with its parent, shares a scratch folder) and runs
the call as a pool item (:func:`~.worker.run_item`: killable at once, timed, its phase in a marker), then sends
the value back through a pipe. The parent waits for the value or the child's exit, whichever comes first, with
the time limit, and says in one line, as the pools do, why a call did not return (crash with the signal, exit
status, time limit, what the child was doing then). A pool (pebble) would add its threads' start-up and their
0.1 s polls at shutdown to every single call.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from slopeland.errors import OutputError

from .base import Outcome
from .interrupts import signals_deferred
from .supervision import describe_exception, exit_text, outside_exit
from .worker import new_scratch, read_marker, run_item, start_worker

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

__all__ = ["supervise_one"]


EXIT_GRACE_S = 0.5
"""How long a child that has sent its outcome may take to exit on its own before it is killed [s]."""


def supervise_one(fn: Callable[[Any], Any], arg: Any, timeout_s: float | None) -> Outcome:
    """``fn(arg)`` in one supervised child process with a time limit of ``timeout_s`` (None: none): its
    :class:`Outcome` (index 0). A full disk in the child (:class:`~slopeland.errors.OutputError`) is raised here;
    an interrupt while it runs kills the child."""
    context = multiprocessing.get_context("fork")
    with signals_deferred():  # scratch folder and child exist completely, or not at all
        scratch = new_scratch()
        marker = str(Path(scratch, "item-0"))
        receive, send = context.Pipe(duplex=False)
        child = context.Process(target=_child, args=(send, fn, arg, scratch, os.getpid(), marker), daemon=True)
        try:
            child.start()
        finally:
            send.close()
    try:
        outcome = _outcome(child, receive, marker, timeout_s)
        child.join(EXIT_GRACE_S)  # its own exit first (its exit handlers run: coverage.py saves its data there)
        return outcome
    finally:  # an interrupt, a time limit or a child still there after its grace: killed at once
        if child.is_alive():
            child.kill()
        child.join()
        receive.close()
        shutil.rmtree(scratch, ignore_errors=True)


def _child(send: Connection, fn: Callable[[Any], Any], arg: Any, scratch: str, owner: int, marker: str) -> None:
    """In the child: start as a pool worker, run the call as an item, send ``("value", (value, seconds))`` or
    ``("error", exception)``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # as pool workers: only the main process decides
    start_worker(scratch, owner)
    try:
        result: tuple[str, Any] = ("value", run_item(fn, arg, marker))
    except BaseException as exc:  # the call's failure is its outcome
        result = ("error", exc)
    try:
        send.send(result)
    except Exception as exc:  # a value or exception that does not pickle
        send.send(("error", RuntimeError(f"the result could not be sent back: {type(exc).__name__}: {exc}")))


def _outcome(child: multiprocessing.process.BaseProcess, receive: Connection, marker: str,
             timeout_s: float | None) -> Outcome:  # fmt: skip
    """The value the child sends, else why it did not: its exit (status or signal) or the time limit."""
    from multiprocessing.connection import wait  # (imported by the first single call, not by every command)

    ready = wait([receive, child.sentinel], timeout_s)
    if receive in ready or receive.poll():
        try:
            kind, payload = receive.recv()
        except (EOFError, OSError):  # died while sending
            kind, payload = "exit", None
        if kind == "value":
            value, elapsed_s = payload
            if timeout_s is not None and elapsed_s > timeout_s:
                return Outcome(0, error=describe_exception(TimeoutError(), timeout_s))
            return Outcome(0, value)
        if kind == "error":
            if isinstance(payload, OutputError):
                raise payload
            return Outcome(0, error=describe_exception(payload, timeout_s, read_marker(marker)))
    if not ready:
        child.kill()
        return Outcome(0, error=describe_exception(TimeoutError(), timeout_s, read_marker(marker)))
    child.join()
    return Outcome(0, error=exit_text(child.exitcode, read_marker(marker)), retry=outside_exit(child.exitcode))
