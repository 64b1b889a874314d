"""Opening recordings in the Rerun viewer (``slopeland view``), or saying how when there is no display."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path


def has_display() -> bool:
    """True when a viewer window can open: macOS/Windows, or an X11/Wayland display is set."""
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(paths: Sequence[str | Path]) -> int:
    """Open recordings in the Rerun viewer (blocks until it closes); without a display say how, and return 0.

    Returns the viewer's exit code, or 2 (one line on stderr) when no path is given or a file does not exist.
    """
    missing = [str(p) for p in paths if not Path(p).is_file()]
    if not paths or missing:
        print(f"slopeland view: no such recording: {' '.join(missing) or '(none given)'}", file=sys.stderr)
        return 2
    files = shlex.join(str(p) for p in paths)
    if not has_display():
        print(
            f"no display: copy the files to a machine with one and run `rerun {files}`, "
            f"or serve them from here with `rerun --serve-web {files}` and open the printed URL"
        )
        return 0
    try:
        return subprocess.call([sys.executable, "-m", "rerun_cli", *map(str, paths)])
    except KeyboardInterrupt:
        return 130
