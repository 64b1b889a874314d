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
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .reports.signal_compare import SignalTolerance

__all__ = ["CompareOptions", "compare_command"]


@dataclass(frozen=True)
class CompareOptions:
    """What ``slopeland compare`` was asked to do (the CLI's arguments, typed)."""

    base: Path
    new: Path
    out: Path | None = None
    tolerance: float | None = None
    overwrite: bool = False
    signal_atol: tuple[str, ...] = ()
    """``--signal-atol`` values: a number (every signal) or SIGNAL=NUMBER."""
    signal_rtol: tuple[str, ...] = ()


COMPARE_FILES = ("compare.json", "compare.html")
"""What ``compare --out`` writes."""


def compare_command(opts: CompareOptions, command: str = "slopeland compare") -> int:
    """Compare NEW with BASE; print the result, write it into ``--out`` (owned by this run: locked, its files
    claimed: compare.json, compare.html and the changed pairs' signal overlays; nothing else touched); return
    the exit code."""
    from .campaign.wilson import wilson_interval
    from .reports.compare import DEFAULT_TOLERANCE, compare_runs, load_run, run_comparison
    from .reports.manifest import owned_output

    base, new = load_run(opts.base), load_run(opts.new)
    tolerance = DEFAULT_TOLERANCE if opts.tolerance is None else opts.tolerance
    signals = signal_tolerance(opts)
    checked = compare_runs(base, new, tolerance=tolerance, interval=wilson_interval)  # bad input refused before --out
    with contextlib.ExitStack() as stack:
        out = claim = None
        if opts.out is not None:
            folder = stack.enter_context(owned_output(opts.out, command, overwrite=opts.overwrite))
            folder.claim(COMPARE_FILES)
            out, claim = folder.root, folder.claim  # (each signal overlay claimed as it is drawn)
        comparison, text, written = run_comparison(base, new, out, tolerance=tolerance, interval=wilson_interval,
                                                   signals=signals, claim=claim, compared=checked)  # fmt: skip
        if written is not None:
            folder.record([*written, *(out / d.plot for d in comparison.signals if d.plot)])
    print(text)
    if written is not None:
        print(f"wrote {written[0]}, {written[1]}")
    return comparison.exit_code


def signal_tolerance(opts: CompareOptions) -> SignalTolerance:
    """The signal band of ``--signal-atol`` / ``--signal-rtol`` (one line, exit 2, on a bad value)."""
    from .reports.signal_compare import DEFAULT_RTOL, SignalTolerance, parse_tolerances

    atol, atol_by = parse_tolerances("--signal-atol", opts.signal_atol, 0.0)
    rtol, rtol_by = parse_tolerances("--signal-rtol", opts.signal_rtol, DEFAULT_RTOL)
    return SignalTolerance(atol, rtol, atol_by, rtol_by)
