"""Support for tests/test_hostile.py (holds no tests).

- :class:`KilledOnce`: a controller that SIGKILLs its own worker once. It lives here, not in the test module, so
  the workers that import it never import ``conftest`` (which would make a probe cache in their TMPDIR).
- :func:`run_commands`: several ``slopeland`` commands, one after another, in ONE process whose resource limits
  (address space, file size) the test sets when it starts it (``python hostile_support.py REQUEST RESULTS
  WATCHED``): what a subprocess per command proves about a limit, for one process start. Each command's exit
  code, its output at file descriptors 1 and 2, what it added under the folder WATCHED and what it left in TMPDIR
  go to RESULTS.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Any

from slopeland.controller import IndiController

KILL_MARK = Path("out") / "killed.mark"
"""Where :class:`KilledOnce` notes its kill, relative to the working directory (the workers share the run's)."""


class KilledOnce(IndiController):
    """INDI, except that the first landing started while :data:`KILL_MARK` does not exist SIGKILLs its own process
    (what the out-of-memory killer does to a worker) after creating the mark."""

    def reset(self, t0_s, measurements):
        if not KILL_MARK.exists():
            KILL_MARK.write_text("killed")
            os.kill(os.getpid(), signal.SIGKILL)
        super().reset(t0_s, measurements)


def _listing(root: Path) -> set[str]:
    return {str(p) for p in root.rglob("*")}


def _exit_code(argv: list[str]) -> int:
    """``slopeland ARGV`` in this process; an exception escaping ``main`` is printed as Python would."""
    from slopeland.verification.cli import main

    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else int(exc.code is not None)
    except BaseException:
        traceback.print_exc()
        return 1


def _redirect(stdout_fd: int, stderr_fd: int) -> None:
    """File descriptors 1 and 2 made copies of these (Python's buffers flushed first)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(stdout_fd, 1)
    os.dup2(stderr_fd, 2)


def _captured(argv: list[str], out: Path, err: Path) -> int:
    """:func:`_exit_code` with file descriptors 1 and 2 (what workers print too) written to ``out`` and ``err``."""
    saved = os.dup(1), os.dup(2)
    try:
        with open(out, "w") as out_file, open(err, "w") as err_file:
            _redirect(out_file.fileno(), err_file.fileno())
            try:
                return _exit_code(argv)
            finally:
                _redirect(*saved)
    finally:
        for fd in saved:
            os.close(fd)


def run_commands(commands: list[dict[str, Any]], scratch: Path, watched: Path) -> list[dict[str, Any]]:
    """Each command (``argv``, ``cwd``: its working directory) in turn; their outcomes (files of this process's
    own in ``scratch``)."""
    tmpdir = Path(tempfile.gettempdir())
    tempfile.tempdir = str(scratch)
    import multiprocessing.util

    multiprocessing.util.get_temp_dir()  # this process's own (its fork server's sockets), outside TMPDIR
    tempfile.tempdir = None
    outcomes = []
    for number, command in enumerate(commands):
        os.chdir(command["cwd"])
        before = _listing(watched)
        out, err = scratch / f"{number}.out", scratch / f"{number}.err"
        code = _captured(command["argv"], out, err)
        outcomes.append({"returncode": code, "stdout": out.read_text(), "stderr": err.read_text(),
                         "new": sorted(_listing(watched) - before),
                         "tmpdir": sorted(p.name for p in tmpdir.iterdir())})  # fmt: skip
    return outcomes


if __name__ == "__main__":
    request, results, watched = map(Path, sys.argv[1:4])
    results.write_text(json.dumps(run_commands(json.loads(request.read_text()), results.parent, watched)))
