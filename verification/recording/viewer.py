"""Opening recordings in the Rerun viewer (``slopeland view``), or saying how when there is no display.

``--at T`` opens them with the time cursor at T s of ``sim_time``, paused: through Rerun 0.41's viewer client
(:class:`rerun.experimental.ViewerClient`: spawn, open, ``set_time``), which seeks local files directly; the
viewer then stays open on its own and the command returns. A time past the end of the (last) recording is
refused, one line and exit 2, before any viewer starts."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def has_display() -> bool:
    """True when a viewer window can open: macOS/Windows, or an X11/Wayland display is set."""
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(paths: Sequence[str | Path], at_s: float | None = None) -> int:
    """Open recordings in the Rerun viewer (blocks until it closes; with ``at_s``, returns once the viewer shows
    that instant); without a display say how, and return 0.

    Returns the viewer's exit code, or 2 (one line on stderr) when no path is given, a file does not exist or
    ``at_s`` is past a recording's end.
    """
    missing = [str(p) for p in paths if not Path(p).is_file()]
    if not paths or missing:
        print(f"slopeland view: no such recording: {' '.join(missing) or '(none given)'}", file=sys.stderr)
        return 2
    files = shlex.join(str(p) for p in paths)
    if at_s is not None:
        try:
            check_instant(paths[-1], at_s)
        except ValueError as exc:
            print(f"slopeland view: {exc}", file=sys.stderr)
            return 2
    if not has_display():
        seek = "" if at_s is None else f", then move the time cursor to {at_s:g} s of sim_time"
        print(
            f"no display: copy the files to a machine with one and run `rerun {files}`{seek}, "
            f"or serve them from here with `rerun --serve-web {files}` and open the printed URL"
        )
        return 0
    if at_s is not None:
        open_at(paths, at_s, checked=True)
        return 0
    try:
        return subprocess.call([sys.executable, "-m", "rerun_cli", *map(str, paths)])
    except KeyboardInterrupt:
        return 130


SIM_TIME = "sim_time"
"""The timeline ``--at`` seeks (every slopeland recording has it: seconds of simulated time)."""


def open_at(
    paths: Sequence[str | Path], at_s: float, *, headless: bool = False, port: int | None = None, checked: bool = False
) -> Any:
    """A viewer (spawned; ``headless`` for tests and screenshots) showing ``paths`` with the time cursor at
    ``at_s`` of ``sim_time`` on the last recording, paused; its :class:`~rerun.experimental.ViewerClient`.
    Raises ValueError, before any viewer starts, when ``at_s`` is outside that recording's time (``checked``:
    the caller has checked it)."""
    from rerun.experimental import ViewerClient

    if not checked:  # (``view`` checked it before deciding how to open the files)
        check_instant(paths[-1], at_s)
    rerun = str(Path(sys.executable).with_name("rerun"))
    client = ViewerClient.spawn(headless=headless, port=port or _free_port(), executable_path=rerun,
                                hide_welcome_screen=True)  # fmt: skip
    opened = client.open([str(Path(p).resolve()) for p in paths])
    client.set_time(SIM_TIME, duration=at_s, play_state="paused", recording=opened.store_ids[-1])
    return client


def check_instant(path: str | Path, at_s: float) -> None:
    """Raise ValueError (one line) when ``at_s`` is not within the recording's ``sim_time`` [s]."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import rerun as rr

    try:
        batches = [c.to_record_batch() for c in rr.chunk.RrdReader(Path(path)).stream().to_chunks()
                   if not c.is_static]  # fmt: skip
        times_ns = [b.column(SIM_TIME).cast(pa.int64()) for b in batches if SIM_TIME in b.schema.names]
    except (RuntimeError, OSError, ValueError) as exc:  # (the reader's own errors: not a recording)
        raise ValueError(f"{path}: not a readable Rerun recording ({str(exc).splitlines()[0]})") from None
    end_s = max((pc.max(t).as_py() * 1e-9 for t in times_ns if len(t)), default=0.0)
    if not 0.0 <= at_s <= end_s:
        raise ValueError(f"--at {at_s:g} s: the recording {Path(path).name} spans 0-{end_s:g} s of {SIM_TIME}")


def _free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])
