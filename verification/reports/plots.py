"""One PNG per scenario: h, hdot, y1 vs setpoint, y2 (with the engagement band), phi vs alpha, u1, u2.

Each panel carries vertical markers at roll engagement, drift engagement and touchdown, and a cross at
``t_worst_s`` of each failed verdict whose signal it shows. A :class:`ScenarioPlotter` draws its figure once
and only swaps data between scenarios (no pyplot, Agg canvas), so a campaign's plots stay cheap.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from slopeland.verification.cosim.trace import Trace, derived_columns
from slopeland.verification.monitors.verdict import Verdict
from slopeland.verification.reports.model import mentioned_signal


@dataclass(frozen=True)
class Series:
    """One line of a panel: the trace signal it draws, its legend label and line style."""

    signal: str
    label: str
    style: str = "-"


@dataclass(frozen=True)
class Panel:
    """One axes: y label, lines (the first carries verdict markers) and the signals or metrics it shows."""

    ylabel: str
    series: tuple[Series, ...]
    aliases: tuple[str, ...] = ()

    @property
    def signals(self) -> tuple[str, ...]:
        return tuple(s.signal for s in self.series) + self.aliases


PANELS = (
    Panel("h [m]", (Series("h", "h"),), ("h_L", "h_R", "meas_h", "h_roll_engaged_m")),
    Panel("hdot [m/s]", (Series("hdot", "hdot"),), ("hdot_L", "hdot_R", "vZ", "vz_touchdown")),
    Panel("y1 [1/s]", (Series("y1", "y1"), Series("setpoint", "setpoint", "--")), ("track_error", "rmse_div")),
    Panel("y2 [1/s]", (Series("y2", "y2"),), ("rmse_y2",)),
    Panel(
        "angle [deg]",
        (Series("phi_deg", "phi"), Series("alpha_deg", "alpha", "--")),
        (
            "phi",
            "alpha",
            "roll_error_deg",
            "meas_phi",
            "phi_touchdown_deg",
            "roll_error_touchdown_deg",
            "max_abs_phi_deg",
        ),
    ),
    Panel("u1 [N]", (Series("u1", "u1 commanded"), Series("u1_applied", "u1 applied", "--"))),
    Panel("u2 [N.m]", (Series("u2", "u2 commanded"), Series("u2_applied", "u2 applied", "--"))),
)
EVENTS = {
    "roll_engaged": ("roll engaged", "tab:orange"),
    "drift_engaged": ("drift engaged", "tab:purple"),
    "touchdown": ("touchdown", "tab:red"),
}
"""Trace events marked on every panel (legend on the first): event -> (label, colour)."""
MAX_LISTED = 14
"""Failed verdicts listed in the info box of a plot."""


def plot_signals(trace: Trace) -> dict[str, np.ndarray]:
    """The columns the panels draw: the trace's, plus the derived ones it lacks (:func:`derived_columns`)."""
    return dict(trace.columns) | derived_columns(trace.columns)


def panel_of(verdict: Verdict, hint: str = "") -> int | None:
    """Index of the panel showing the signal that ``hint`` (the check) or else the reason names first."""
    names = [name for panel in PANELS for name in panel.signals]
    for text in (hint, verdict.reason):
        signal = mentioned_signal(text, names)
        if signal is not None:
            return _panel_index(signal)
    return None


def _panel_index(signal: str) -> int:
    return next(i for i, panel in enumerate(PANELS) if signal in panel.signals)


class ScenarioPlotter:
    """A reusable figure with every line and marker in place; :meth:`plot` fills it with one trace."""

    def __init__(self, dpi: int = 80) -> None:
        self._dpi = dpi
        self._fig = Figure(figsize=(12, 9.5))
        FigureCanvasAgg(self._fig)
        self._fig.subplots_adjust(left=0.07, right=0.98, top=0.93, bottom=0.06, hspace=0.42, wspace=0.18)
        grid = self._fig.subplots(4, 2, sharex=True).ravel()
        self._axes = grid[: len(PANELS)]
        self._info_ax = grid[-1]
        self._info_ax.axis("off")
        self._info = self._info_ax.text(0, 1, "", va="top", ha="left", family="monospace", fontsize=8)
        self._title = self._fig.suptitle("")
        self._lines = [
            [ax.plot([], [], s.style, lw=1.2, label=s.label)[0] for s in panel.series]
            for ax, panel in zip(self._axes, PANELS, strict=True)
        ]
        self._events = [
            {
                name: ax.axvline(0, color=colour, lw=0.9, ls=":", label=label if i == 0 else "_event")
                for name, (label, colour) in EVENTS.items()
            }
            for i, ax in enumerate(self._axes)
        ]
        y2_ax = self._axes[_panel_index("y2")]
        self._band = [y2_ax.axhline(0, color="0.5", lw=0.8, ls="--", label=label) for label in ("±epsilon_y", "_band")]
        for ax, panel in zip(self._axes, PANELS, strict=True):
            ax.set_ylabel(panel.ylabel)
            ax.grid(True, lw=0.3)
            ax.locator_params(nbins=5)
            ax.set_ymargin(0.12)
        for ax in self._axes[-2:]:
            ax.set_xlabel("t [s]")
            ax.xaxis.set_tick_params(labelbottom=True)

    def plot(
        self,
        trace: Trace,
        path: str | Path,
        verdicts: Iterable[Verdict] = (),
        hints: Mapping[str, str] | None = None,
    ) -> Path:
        """Draw ``trace`` (and markers for the failed ``verdicts``) into the PNG at ``path``."""
        cols = plot_signals(trace)
        t = trace.t
        for lines, panel in zip(self._lines, PANELS, strict=True):
            for line, series in zip(lines, panel.series, strict=True):
                present = series.signal in cols
                line.set_visible(present)
                if present:
                    line.set_data(t, cols[series.signal])
                else:
                    line.set_data([], [])
        self._set_events(trace.events)
        eps = trace.info.epsilon_y_per_s
        for line, sign in zip(self._band, (1, -1), strict=True):
            line.set_visible(eps is not None)
            line.set_ydata([sign * (eps or 0.0)] * 2)
        failed = [v for v in verdicts if not v.passed]
        transient = self._mark(failed, cols, hints or {})
        legends = [self._legend(ax) for ax in self._axes]
        self._info.set_text(_info_text(trace, failed))
        self._title.set_text(f"{trace.info.scenario_id}   end: {trace.metrics.get('end_reason')}")
        for ax in self._axes:
            ax.relim(visible_only=True)
            ax.autoscale_view()
        if len(t) > 1:
            self._axes[0].set_xlim(t[0], t[-1])
        self._fig.savefig(path, dpi=self._dpi, format="png", pil_kwargs={"compress_level": 1})
        for artist in transient + legends:
            artist.remove()
        return Path(path)

    def _set_events(self, events: Mapping[str, float | None]) -> None:
        for per_axis in self._events:
            for name, line in per_axis.items():
                t_event = events.get(name)
                line.set_visible(t_event is not None)
                line.set_xdata([t_event or 0.0] * 2)

    def _mark(self, failed: list[Verdict], cols: Mapping[str, np.ndarray], hints: Mapping[str, str]) -> list[Artist]:
        """Crosses at t_worst_s on the panel of each failed verdict's signal; returns the artists drawn."""
        drawn: list[Artist] = []
        for v in failed:
            index = panel_of(v, hints.get(v.requirement_id, ""))
            signal = None if index is None else PANELS[index].series[0].signal
            if v.t_worst_s is None or signal not in cols:
                continue
            ax = self._axes[index]
            y = float(np.interp(v.t_worst_s, cols["t"], cols[signal]))
            drawn += ax.plot([v.t_worst_s], [y], "x", color="red", ms=9, mew=2)
            label = ax.annotate(v.requirement_id, (v.t_worst_s, y), xytext=(4, 4), textcoords="offset points")
            label.set(color="red", fontsize=7)
            drawn.append(label)
        return drawn

    @staticmethod
    def _legend(ax: Axes) -> Artist:
        handles = [line for line in ax.get_lines() if line.get_visible() and not line.get_label().startswith("_")]
        return ax.legend(handles=handles, fontsize=7, loc="lower left", bbox_to_anchor=(0, 1), ncol=5, frameon=False)


def _info_text(trace: Trace, failed: list[Verdict]) -> str:
    m = trace.metrics
    lines = [
        f"touchdown: {m.get('touchdown')}   t: {_num(m.get('t_touchdown'))} s",
        f"vz: {_num(m.get('vz_touchdown'))} m/s   roll error: {_num(m.get('roll_error_touchdown_deg'))} deg",
        "",
        f"failed verdicts: {len(failed)}",
    ]
    for v in failed[:MAX_LISTED]:
        lines.append(f"  {v.requirement_id}: margin {_num(v.margin)} {v.unit} @ t={_num(v.t_worst_s)}")
    if len(failed) > MAX_LISTED:
        lines.append(f"  ... and {len(failed) - MAX_LISTED} more")
    return "\n".join(lines)


def _num(value: object) -> str:
    if value is None:
        return "n/a"
    return f"{value:.3g}" if isinstance(value, float | int) and not isinstance(value, bool) else str(value)
