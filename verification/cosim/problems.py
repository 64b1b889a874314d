"""Problem messages of a refused plant: one problem per line, at most :data:`MAX_PROBLEMS` lines, each clipped.

A refusal is bad input (exit 2): one header line naming the FMU (and mapping), then one line per distinct
problem; past :data:`MAX_PROBLEMS` a last line says how many more there are and where to see them all
(``slopeland fmu check``). No line is longer than :data:`MAX_LINE_CHARS` (:func:`clip`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

MAX_PROBLEMS = 10
"""Problems listed in one message; the rest are counted."""
MAX_LINE_CHARS = 300
"""Longest line of a message (longer ones end in "...")."""


def clip(line: str, limit: int = MAX_LINE_CHARS) -> str:
    """``line`` cut to ``limit`` characters by dropping its middle (" ... "): the head names what failed, the
    tail usually says why."""
    if len(line) <= limit:
        return line
    head = (limit - 5) * 2 // 3
    return f"{line[:head]} ... {line[len(line) - (limit - 5 - head) :]}"


def check_command(fmu_path: str | Path, map_path: str | Path | None) -> str:
    """The ``slopeland fmu check`` command that lists every problem of this plant."""
    return f"slopeland fmu check {fmu_path}" + (f" --map {map_path}" if map_path else "")


def problem_text(head: str, problems: Sequence[str], more_hint: str) -> str:
    """``head: problem`` for one problem (on two lines when that is too long); else ``head: N problems`` and one
    ``  - problem`` line per distinct problem (at most :data:`MAX_PROBLEMS`, then ``  ... and N more
    (more_hint)``). Every line clipped."""
    unique = list(dict.fromkeys(problems))
    if len(unique) == 1 and len(head) + 2 + len(unique[0]) <= MAX_LINE_CHARS:
        return f"{head}: {unique[0]}"
    lines = [clip(f"{head}: {len(unique)} problem{'s' if len(unique) > 1 else ''}")]
    lines += [clip(f"  - {p}") for p in unique[:MAX_PROBLEMS]]
    if len(unique) > MAX_PROBLEMS:
        lines.append(clip(f"  ... and {len(unique) - MAX_PROBLEMS} more ({more_hint})"))
    return "\n".join(lines)
