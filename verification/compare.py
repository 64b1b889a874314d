"""``slopeland compare BASE NEW [--out DIR] [--tolerance X]``: what changed between two runs.

The comparison itself is :mod:`slopeland.verification.reports.compare` (pairs by requirement and scenario id,
campaign pass rates with Wilson intervals); this command loads both files, prints the table, writes
``compare.json`` and ``compare.html`` into ``--out`` when given, and returns the comparison's exit code:
1 when NEW has a gating failure BASE did not have (campaigns: a must pass rate significantly lower), else 0;
2 on bad input.
"""

from __future__ import annotations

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


def compare_command(opts: CompareOptions) -> int:
    """Compare NEW with BASE; print the result, write it into ``--out``; return the exit code."""
    from slopeland.verification.campaign.wilson import wilson_interval
    from slopeland.verification.reports.compare import DEFAULT_TOLERANCE, load_run, run_comparison

    base, new = load_run(opts.base), load_run(opts.new)
    tolerance = DEFAULT_TOLERANCE if opts.tolerance is None else opts.tolerance
    comparison, text, written = run_comparison(base, new, opts.out, tolerance=tolerance, interval=wilson_interval)
    print(text)
    if written is not None:
        print(f"wrote {written[0]}, {written[1]}")
    return comparison.exit_code
