"""``slopeland compare BASE NEW [--out DIR] [--tolerance X]``: what changed between two runs.

The comparison itself is :mod:`slopeland.verification.reports.compare` (pairs by requirement and scenario id,
campaign pass rates with Wilson intervals); this command loads both files, prints the table, writes
``compare.json`` and ``compare.html`` into ``--out`` when given, and returns the comparison's exit code:
1 when NEW has a gating failure BASE did not have (campaigns: a must pass rate significantly lower), else 0;
2 on bad input.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

__all__ = ["CompareOptions", "compare_command"]


@dataclass(frozen=True)
class CompareOptions:
    """What ``slopeland compare`` was asked to do (the CLI's arguments, typed)."""

    base: Path
    new: Path
    out: Path | None = None
    tolerance: float | None = None
    overwrite: bool = False


COMPARE_FILES = ("compare.json", "compare.html")
"""What ``compare --out`` writes."""


def compare_command(opts: CompareOptions, command: str = "slopeland compare") -> int:
    """Compare NEW with BASE; print the result, write it into ``--out`` (owned by this run: locked, its two files
    claimed, nothing else touched); return the exit code."""
    from .campaign.wilson import wilson_interval
    from .reports.compare import DEFAULT_TOLERANCE, compare_runs, load_run, run_comparison
    from .reports.manifest import owned_output

    base, new = load_run(opts.base), load_run(opts.new)
    tolerance = DEFAULT_TOLERANCE if opts.tolerance is None else opts.tolerance
    compare_runs(base, new, tolerance=tolerance, interval=wilson_interval)  # bad input refused before --out
    with contextlib.ExitStack() as stack:
        out = None
        if opts.out is not None:
            folder = stack.enter_context(owned_output(opts.out, command, overwrite=opts.overwrite))
            folder.claim(COMPARE_FILES)
            out = folder.root
        comparison, text, written = run_comparison(base, new, out, tolerance=tolerance, interval=wilson_interval)
        if written is not None:
            folder.record(written)
    print(text)
    if written is not None:
        print(f"wrote {written[0]}, {written[1]}")
    return comparison.exit_code
