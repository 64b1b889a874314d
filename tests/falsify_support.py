"""A slopeland command in a child process, stopped at a named stage and signalled there (test_interrupt_stages.py,
test_falsify.py).

The child runs with the pause hook (``SLOPELAND_TEST_PAUSE_AT=stage[:N]``, verification/executors/interrupts.py):
it writes ``SLOPELAND_TEST_PAUSE_FILE`` on arrival and waits there, so the signal lands at a known instant, never
after a sleep. The signal goes to the child's whole process group (its workers too), as a terminal or a batch system
sends it, or to the command alone (``kill PID``: its workers are its own to stop). ``TMPDIR`` is the test's folder,
so anything written outside the output folder shows there.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

__all__ = ["MARKER", "WAIT_S", "signal_at_stage"]

WAIT_S = 120.0
"""How long a command may take to reach its stage, or to end after the signal: a command that never arrives (or
never ends) is a hang and the test fails; not a timing oracle."""
MARKER = "paused"
"""The file (in the test's folder) the child writes when it reaches the stage."""


def signal_at_stage(args: list[str], folder: Path, stage: str, signum: signal.Signals = signal.SIGTERM, *,
                    group: bool = True) -> subprocess.CompletedProcess[str]:  # fmt: skip
    """Run ``slopeland ARGS`` in ``folder`` until it pauses at ``stage``, send ``signum`` to its process group (or
    to the command alone: ``group=False``) and return how it ended (exit code, stdout, stderr). Fails the test when
    the stage is never reached."""
    marker = folder / MARKER
    env = {**os.environ, "SLOPELAND_TEST_PAUSE_AT": stage, "SLOPELAND_TEST_PAUSE_FILE": str(marker),
           "TMPDIR": str(folder)}  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-m", "slopeland.verification.cli", *args], cwd=folder, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + WAIT_S
    while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    if not marker.exists():
        proc.kill()
        stdout, stderr = proc.communicate()
        pytest.fail(f"slopeland {' '.join(args)} never reached stage {stage!r} (exit {proc.returncode}):\n"
                    f"{stdout}\n{stderr}")  # fmt: skip
    if group:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    try:
        stdout, stderr = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:  # a hang after the signal: end the group, then fail on the timeout
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
