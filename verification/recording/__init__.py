"""Stage: Rerun recordings of landings (one ``.rrd`` per run) and opening them in the viewer.

- :mod:`.writer`: :func:`write_recording` / :func:`record_trace` (plots, 2D scene, events, verdicts, blueprint);
- :mod:`.scene`: the 2D landing scene; :mod:`.style`: entity paths, plot series, colours (plain data);
- :mod:`.viewer`: :func:`view` (``slopeland view``).

The writer imports rerun; this package imports it only when :func:`write_recording` or :func:`record_trace`
is first used (``slopeland.verification.recording.write_recording`` works as before).
"""

from __future__ import annotations

from typing import Any


def __getattr__(name: str) -> Any:
    if name in ("record_trace", "write_recording"):
        from slopeland.verification.recording import writer

        return getattr(writer, name)
    if name == "view":
        from slopeland.verification.recording.viewer import view

        return view
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
