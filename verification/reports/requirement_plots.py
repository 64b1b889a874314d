"""One PNG per failed requirement: every failing scenario's checked signal with the limits, window, worst point.

One panel per :class:`~slopeland.verification.monitors.checked.CheckedSignal`. Temporal checks (and metrics
over a window or the whole run) are drawn against time, with each scenario's evaluation window shaded in its
colour; a metric taken at an event (``vz_touchdown`` at touchdown) against the time to that event, the last
:data:`BEFORE_EVENT_S` seconds, the worst point at 0 (a run without the event is aligned on its end, and its
legend says so); a time metric (``t_touchdown``) against time with the limit as a vertical line.

The legend stays inside the figure at any count: up to :data:`FULL_LABELS_MAX` scenarios it names each by key and
id, beyond that by key only (the report's keys table maps them), a dagger marking a run aligned on its end, in as
many columns as the panel's height needs; a time-varying limit (each scenario's own) has one entry, not one per
scenario.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..cosim.trace import Trace
from ..monitors.checked import CheckedSignal
from ..monitors.verdict import Verdict
from .lean_axes import lean
from .png import save_png

__all__ = ["BEFORE_EVENT_S", "FULL_LABELS_MAX", "Failing", "plot_requirement", "requirement_figure"]

BEFORE_EVENT_S = 6.0
"""How much of the run before the evaluation instant a metric plot shows [s]."""
AFTER_EVENT_S = 0.5
FULL_LABELS_MAX = 12
"""Up to this many failing scenarios the legend gives each one's key and id; beyond, its key only."""
_LEGEND_FONT_PT = 8
Failing = tuple[str, Trace, Verdict]
"""(legend label, trace, failed verdict) of one failing scenario; a label whose first word ends in ``*`` (a
baseline scenario) is drawn dotted."""
_COLOURS = [f"C{i}" for i in range(10)]


def _event_time(trace: Trace, event: str) -> float | None:
    if event == "start":
        return float(trace.t[0])
    if event == "end":
        return float(trace.t[-1])
    value = trace.events.get(event)
    return None if value is None else float(value)


def plot_requirement(path: str | Path, title: str, checks: Sequence[CheckedSignal], failing: Sequence[Failing],
                     dpi: int = 72) -> Path:  # fmt: skip
    """Draw the overlay of ``failing`` for ``checks`` into the PNG at ``path``."""
    return save_png(requirement_figure(title, checks, failing), path, dpi)


def requirement_figure(title: str, checks: Sequence[CheckedSignal], failing: Sequence[Failing]) -> Figure:
    """The overlay of ``failing`` for ``checks`` as a figure (Agg canvas), not yet drawn."""
    height_in = 0.7 + 3.0 * len(checks)
    fig = Figure(figsize=(14, height_in))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.06, right=0.7, top=1 - 0.55 / height_in, bottom=0.5 / height_in, hspace=0.45)
    axes = fig.subplots(len(checks), 1, squeeze=False)[:, 0]
    compact = len(failing) > FULL_LABELS_MAX
    bottoms = [a.get_position().y1 for a in axes[1:]] + [0.0]
    for ax, check, below in zip(axes, checks, bottoms, strict=True):
        unaligned = False
        for i, (label, trace, verdict) in enumerate(failing):
            colour = _COLOURS[i % len(_COLOURS)]
            name = label.split(" ")[0] if compact else label
            if check.at is not None:
                unaligned |= not _at_event(ax, check, name, trace, verdict, colour, compact=compact)
            else:
                _over_time(ax, check, name, trace, verdict, colour, first=i == 0)
        _limits(ax, check)
        unit = f" [{check.unit}]" if check.unit else ""
        ax.text(0.0, 1.02, f"{check.label}{unit}", transform=ax.transAxes, fontsize=10, va="bottom")
        if compact and unaligned:
            ax.set_xlabel(f"{ax.get_xlabel()};  \u2020 no {check.at}: aligned on the run's end")
        ax.grid(True, lw=0.3)
        ax.tick_params(labelsize=8)
        _legend(ax, below)
    fig.suptitle(title, x=0.07, ha="left", fontsize=12, fontweight="bold")
    lean(axes)
    return fig


def _legend(ax: Axes, below: float) -> None:
    """``ax``'s legend in the figure's right-hand margin from the panel's top down to ``below`` (figure
    fraction: the next panel's top, or the figure's bottom), in as many columns as its entries need."""
    entries = len(ax.get_legend_handles_labels()[1])
    fig = ax.get_figure()
    height_px = (ax.get_position().y1 - below) * fig.get_figheight() * fig.dpi
    rows = max(1, int(height_px / (1.5 * _LEGEND_FONT_PT * fig.dpi / 72.0)))
    ax.legend(fontsize=_LEGEND_FONT_PT, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False,
              ncol=max(1, -(-entries // rows)), columnspacing=1.0, handlelength=1.6)  # fmt: skip


def _at_event(ax: Axes, check: CheckedSignal, label: str, trace: Trace, verdict: Verdict, colour: str, *,
              compact: bool) -> bool:  # fmt: skip
    """The signal against the time to the evaluation instant (the run's end when the event never happened);
    whether the event happened. ``compact``: the legend marks a run without it with a dagger."""
    t_event = _event_time(trace, check.at or "end")
    aligned = t_event is not None
    t0 = t_event if aligned else float(trace.t[-1])
    keep = (trace.t >= t0 - BEFORE_EVENT_S) & (trace.t <= t0 + AFTER_EVENT_S)
    values = check.values(trace)
    note = "" if aligned else "\u2020" if compact else f" (no {check.at}: at run end)"
    style = ":" if label.split(" ")[0].endswith("*") else "-"
    ax.plot(trace.t[keep] - t0, values[keep], color=colour, lw=1.3, ls=style, label=f"{label}{note}")
    if aligned:
        y = float(np.interp(t0, trace.t, values))
        ax.plot([0.0], [y], "X", color=colour, mec="k", mew=0.8, ms=10, zorder=5)
    ax.set_xlabel(f"t - t_{check.at} [s]")
    return aligned


def _over_time(ax: Axes, check: CheckedSignal, label: str, trace: Trace, verdict: Verdict, colour: str, *,
               first: bool) -> None:  # fmt: skip
    """The signal against time, its own limit dashed in its colour (one legend entry for all: ``first``)."""
    values = check.values(trace)
    ax.plot(trace.t, values, color=colour, lw=1.3, label=label, ls=":" if label.split(" ")[0].endswith("*") else "-")
    if check.limit is not None:
        ax.plot(trace.t, check.limit(trace), color=colour, lw=1.0, ls="--",
                label="each one's limit" if first else "_each one's limit")  # fmt: skip
    start, end = (_event_time(trace, e) for e in check.window)
    if start is not None and end is not None and check.time_limit_s is None:
        ax.axvspan(start, end, color=colour, alpha=0.07, lw=0)
    if verdict.t_worst_s is not None:
        y = float(np.interp(verdict.t_worst_s, trace.t, values))
        ax.plot([verdict.t_worst_s], [y], "X", color=colour, mec="k", mew=0.8, ms=10, zorder=5)
    elif check.time_limit_s is not None:
        ax.plot([trace.t[-1]], [values[-1]], "o", color=colour, mec="k", ms=6, zorder=5)
    ax.set_xlabel("t [s]")


def _limits(ax: Axes, check: CheckedSignal) -> None:
    for value, name in ((check.lower, "lower"), (check.upper, "upper")):
        if value is not None:
            ax.axhline(value, color="#c00000", lw=1.2, ls="--", label=f"{name} limit {value:g}")
    if check.time_limit_s is not None:
        ax.axvline(check.time_limit_s, color="#c00000", lw=1.2, ls="--", label=f"time limit {check.time_limit_s:g} s")
