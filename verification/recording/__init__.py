"""Stage: Rerun recordings of landings (one ``.rrd`` per run) and opening them in the viewer.

- :mod:`.writer`: :func:`write_recording` / :func:`record_trace` (plots, 2D scene, events, verdicts, blueprint);
- :mod:`.scene`: the 2D landing scene; :mod:`.style`: entity paths, plot series, colours (plain data);
- :mod:`.viewer`: :func:`view` (``slopeland view``).

The writer imports rerun; this package imports it only when :func:`write_recording` or :func:`record_trace`
is first used (``slopeland.verification.recording.write_recording`` works as before).

The Rerun SDK allocates with mimalloc, which by default reserves its arenas 1 GiB at a time: two of them
(2 GiB of address space, almost none of it touched) in every process that writes a recording. A limit on
address space (``ulimit -v``, a batch system's vmem limit) counts reservations, so a worker well within its
memory would abort in mimalloc. Unless the environment says otherwise, this package sets
``MIMALLOC_ARENA_RESERVE`` to :data:`MIMALLOC_ARENA_RESERVE` before rerun is imported (workers inherit it).
"""

from __future__ import annotations

import os
from typing import Any

MIMALLOC_ARENA_RESERVE = "64MiB"
"""mimalloc's arena reservation for the Rerun SDK (its default: 1 GiB); ignored once rerun is imported."""
os.environ.setdefault("MIMALLOC_ARENA_RESERVE", MIMALLOC_ARENA_RESERVE)


def __getattr__(name: str) -> Any:
    if name in ("record_trace", "write_recording"):
        from . import writer

        return getattr(writer, name)
    if name == "view":
        from .viewer import view

        return view
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
