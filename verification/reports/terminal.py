"""The terminal verdict table: requirements as rows, scenarios as short-keyed columns wrapped to the width."""

from __future__ import annotations

import sys
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..monitors.results import RunResults
from .model import (
    STATUSES,
    ReportView,
    build_view,
    exit_meaning,
    not_exercised,
    rollup,
    rollup_text,
    summarize,
)

_RESET = "\033[0m"
_GAP = "  "


def verdict_table(
    results: RunResults,
    requirements_meta: Sequence[Any],
    *,
    width: int = 120,
    colour: bool | None = None,
    view: ReportView | None = None,
) -> str:
    """The verdict table, scenario legend and summary as text no wider than ``width`` (when labels allow).

    Columns are keyed ``S01``, ``S02``... (legend below the table; ``*`` marks baseline scenarios, which do
    not set the exit code) and wrap into blocks when they do not fit. ``colour=None`` colours only on a TTY;
    ``view``: the run's view when already built.
    """
    if colour is None:
        colour = sys.stdout.isatty()
    view = build_view(results, requirements_meta) if view is None else view
    return "\n".join([*_table(view, width, colour), "", *_legend(view), "", *_summary(results, view, width)])


def _table(view: ReportView, width: int, colour: bool) -> list[str]:
    labels = [(r.id, r.severity, r.unit) for r in view.requirements]
    header_label = ("requirement", "sev", "unit")
    widths = [max(len(row[i]) for row in [header_label, *labels]) for i in range(3)]

    def label(parts: tuple[str, str, str]) -> str:
        return " ".join(p.ljust(w) for p, w in zip(parts, widths, strict=True)) + " |"

    cell_w = max([len(c.text) for c in view.cells.values()] + [len(k) + 1 for k in view.keys.values()], default=4)
    per_block = max(1, (width - len(label(header_label))) // (cell_w + len(_GAP)))
    scenarios = list(view.scenarios)
    lines: list[str] = []
    for start in range(0, len(scenarios), per_block):
        block = scenarios[start : start + per_block]
        heads = [view.marked_key(s).ljust(cell_w) for s in block]
        if lines:
            lines.append("")
        lines.append(label(header_label) + _GAP + _GAP.join(heads).rstrip())
        for r, parts in zip(view.requirements, labels, strict=True):
            cells = [view.cell(r.id, s.scenario_id) for s in block]
            texts = [_paint(c.text.ljust(cell_w), c.status, colour) for c in cells]
            lines.append((label(parts) + _GAP + _GAP.join(texts)).rstrip())
    return lines


def _paint(text: str, status: str, colour: bool) -> str:
    return f"{STATUSES[status].ansi}{text}{_RESET}" if colour else text


def _legend(view: ReportView) -> list[str]:
    lines = ["Scenarios (* = baseline: verified and reported, not gating):"]
    for s in view.scenarios:
        key = view.marked_key(s)
        note = f"  ERROR: {s.error}" if s.error is not None else ""
        tags = f" [{', '.join(s.tags)}]" if s.tags else ""
        lines.append(f"  {key:<5} {s.scenario_id}{tags}{note}")
    return lines


def _summary(results: RunResults, view: ReportView, width: int) -> list[str]:
    summary = summarize(results, view)
    counts = ", ".join(f"{n} {status}" for status, n in summary.counts.items())
    failing: dict[str, list[str]] = {r.id: [] for r in view.requirements}
    for v in summary.gating_failures:
        failing[v.requirement_id].append(view.keys[v.scenario_id])
    gating = [f"{req} fails on {', '.join(keys)}" for req, keys in failing.items() if keys]
    if summary.errored_gating_scenarios:
        gating.append(f"errored: {', '.join(view.keys[sid] for sid in summary.errored_gating_scenarios)}")
    text = f"Gating: {'; '.join(gating)}"  # (never broken inside a requirement ID: "LND-" / "ACT-001")
    lines = textwrap.wrap(text, width, subsequent_indent="  ", break_on_hyphens=False) if gating else []
    lines.append(f"Requirements (non-baseline scenarios): {rollup_text(rollup(view))}")
    for kind, ids in not_exercised(view).items():
        if ids:
            lines.append(f"Not exercised ({kind}): {', '.join(ids)}")
    if results.partial:
        lines.append(f"PARTIAL: {results.partial}")
    lines.append(
        f"Summary: {counts} over {summary.scenarios} scenarios ({summary.baseline_scenarios} baseline, "
        f"{len(summary.errored_scenarios)} errored); {summary.gating_count} gating"
    )
    lines.append(f"Exit {summary.exit_code}: {exit_meaning(summary.exit_code)}")
    return lines


def verify_summary(report: Any, timings_s: Mapping[str, float], jobs: int, out: Path) -> str:
    """What verify prints once its reports are written: the verdict table, the timing line, where the reports
    are, and the comparison with ``--against`` (``report``: the reports' :class:`ReportSet`)."""
    compared = [str(report.paths[k]) for k in ("compare html", "compare json") if k in report.paths]
    written = ", ".join([str(report.paths[k]) for k in ("html", "junit", "json")] + compared)
    lines = [report.table, verify_timing_line(timings_s, jobs), f"reports: {written}; traces and recordings in {out}/"]
    return "\n".join(lines + ([] if report.comparison is None else ["", report.comparison]))


def verify_timing_line(t: Mapping[str, float], jobs: int) -> str:
    """The timing line under verify's table: wall time, the campaign on ``jobs`` workers, CPU seconds per stage."""
    return (
        f"\nwall {t['total_wall']:.1f} s (campaign {t['campaign_wall']:.1f} s on {jobs} workers; CPU: simulation "
        f"{t.get('simulation_cpu', 0):.1f} s, monitors {t.get('monitors_cpu', 0):.2f} s, recordings "
        f"{t.get('recordings_cpu', 0):.1f} s, scenario plots {t.get('plots_cpu', 0):.1f} s; "
        + (f"overlays on the workers {t['overlays']:.1f} s, " if "overlays" in t else "")
        + f"plots after the sweep {t.get('plots', 0):.1f} s)"
    )
