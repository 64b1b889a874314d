"""Session-wide test settings and fixtures.

- The probe cache (``SLOPELAND_CACHE_DIR``) in a folder of this session only, so no test reads a pass another
  session left behind, and every child process the tests start (and every pytest-xdist worker) shares it.
- ``slopeland``: the CLI in this process (``main([...])``), its output captured at the file descriptors (what its
  workers print too), returned as the :class:`subprocess.CompletedProcess` a subprocess run gives. Tests use it
  wherever the guarantee is not about processes; a subprocess only for signals, crashes, limits and locks.
- ``default_verify``: ONE run of the default set (``slopeland verify --no-plots --no-rrd``) per session, read by
  the page and golden tests instead of each flying its own.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest

_SESSION_CACHE = "SLOPELAND_TEST_SESSION_CACHE"
"""The session's probe cache, set by the pytest process that starts the pytest-xdist workers (they share it)."""
if os.environ.get("PYTEST_XDIST_WORKER") and os.path.isdir(os.environ.get(_SESSION_CACHE, "")):
    _CACHE = os.environ[_SESSION_CACHE]  # reports are written atomically: two workers may write the same one
else:
    _CACHE = tempfile.mkdtemp(prefix="slopeland-test-cache-")
    atexit.register(shutil.rmtree, _CACHE, True)
    os.environ[_SESSION_CACHE] = _CACHE
os.environ["SLOPELAND_CACHE_DIR"] = _CACHE


_OWN_BASETEMP: list[str | None] = [None]
"""The base folder this session made (never one given with ``--basetemp``)."""


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config: pytest.Config) -> None:
    """A short base folder for ``tmp_path`` (``/tmp/slt-XXXXXXXX``, removed after a session that passed): under
    pytest-xdist the default one (``/tmp/pytest-of-USER/pytest-N/popen-gwN/...``) makes a TMPDIR the tests give
    a command too long for the AF_UNIX socket of its fork server (at most 107 bytes)."""
    if config.option.basetemp is None and not os.environ.get("PYTEST_XDIST_WORKER"):
        config.option.basetemp = _OWN_BASETEMP[0] = tempfile.mkdtemp(prefix="slt-")


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if exitstatus == 0 and _OWN_BASETEMP[0]:  # a failed session keeps its folders to look at
        shutil.rmtree(_OWN_BASETEMP[0], ignore_errors=True)


_PROCESS_WARNING_FILTERS = list(warnings.filters)
"""The warning filters a ``slopeland`` process starts with (pytest changes them per test)."""

Completed = subprocess.CompletedProcess
Cli = Callable[..., Completed]


def _main(argv: list[str]) -> int:
    """``slopeland ARGV`` in this process: its exit code (``SystemExit``'s for argparse errors and ``--help``)."""
    from slopeland.verification.cli import main

    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else int(exc.code is not None)


def slopeland_in_process(*args: str | Path) -> Completed:
    """``slopeland ARGS`` in this process, its Python-level output captured: for fixtures wider than one test
    (the ``slopeland`` fixture captures at the file descriptors, and is per test)."""
    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = _main(argv)
    return subprocess.CompletedProcess(["slopeland", *argv], code, out.getvalue(), err.getvalue())


@pytest.fixture
def slopeland(capfd: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch) -> Cli:
    """``slopeland(*args, env=None, cwd=None)``: the CLI in this process, as a user's terminal would see it.

    Exit code: what ``main`` returns, or the code of ``SystemExit`` (argparse's usage errors, ``--help``).
    stdout/stderr: everything written to file descriptors 1 and 2 meanwhile (workers' output included), and the
    warnings a process would print with Python's default filters. ``env`` entries stay set until the test ends.
    """

    def run(*args: str | Path, env: dict[str, str] | None = None, cwd: Path | None = None) -> Completed:
        for name, value in (env or {}).items():
            monkeypatch.setenv(name, value)
        if cwd is not None:
            monkeypatch.chdir(cwd)
        argv = [str(a) for a in args]
        capfd.readouterr()
        with warnings.catch_warnings(record=True) as caught:
            warnings.filters[:] = _PROCESS_WARNING_FILTERS
            code = _main(argv)
        out, err = capfd.readouterr()
        err += "".join(warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line) for w in caught)
        return subprocess.CompletedProcess(["slopeland", *argv], code, out, err)

    return run


@pytest.fixture(scope="session")
def default_verify(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    """ONE ``slopeland verify`` of the default set per session (`make verify` without plots and recordings, two
    workers): its exit code and output folder, read by the page and golden tests (``xdist_group``
    ``default-verify`` keeps them on one worker, so it flies once). Without plots: every image of the report sits
    in a collapsed ``<details>``, so the page as loaded measures the same; the plots cost two thirds of the run.
    The embedded images are checked where a verify flies with plots (tests/test_verify_cli.py)."""
    out = tmp_path_factory.mktemp("default-verify") / "verify"
    proc = slopeland_in_process("verify", "--out", out, "--jobs", "2", "--no-plots", "--no-rrd")
    assert proc.returncode in (0, 1), proc.stderr
    return proc.returncode, out
