"""PNG plots of a scenario: one set of panels per scenario (:class:`ScenarioPlotter`).

Panels: h; vertical speed vZ (with hdot, which on a slope is not vZ); y1 with the setpoint; y2 with the ±epsilon_y
band; lateral drift Y - Y(0); vY; phi with alpha; roll error phi - alpha; u1 and u2 commanded and applied (for a
disturbed landing, its disturbance forces and moment on right-hand axes of those two panels). Each
panel carries vertical lines at roll engagement, drift engagement and touchdown, and a cross at ``t_worst_s`` of
each failed verdict on the panel of the signal its requirement checks
(:func:`~slopeland.verification.monitors.checked.checked_signals`; for requirements known only by their text, the
first signal the check or reason names). The figure is drawn once and only its data swapped (no pyplot, Agg
canvas), so many scenarios stay cheap.

The overlay per failed requirement is :func:`~slopeland.verification.reports.requirement_plots.plot_requirement`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..cosim.trace import DRIFT, Trace, signal_columns
from ..monitors.checked import CheckedSignal
from ..monitors.verdict import Verdict
from .lean_axes import lean
from .model import mentioned_signal
from .png import save_png

"""The plotted lateral drift Y - Y(0) [m]."""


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
    Panel(
        "height h [m], its estimate h_est (dotted)",
        (Series("h", "h"), Series("h_est", "h_est", ":")),
        ("h_L", "h_R", "meas_h", "h_roll_engaged_m"),
    ),
    Panel(
        "vertical speed [m/s]: vZ (solid), dh/dt (dashed)",
        (Series("vZ", "vZ"), Series("hdot", "hdot", "--")),
        ("hdot_L", "hdot_R", "vz_touchdown", "v_normal_touchdown"),
    ),
    Panel(
        "mean divergence y1 [1/s], setpoint (dashed)",
        (Series("y1", "y1"), Series("setpoint", "setpoint", "--")),
        ("track_error", "rmse_div", "div_L", "div_R"),
    ),
    Panel("divergence difference y2 [1/s], ±epsilon_y (dashed)", (Series("y2", "y2"),), ("rmse_y2",)),
    Panel("lateral drift Y - Y(0) [m]", (Series(DRIFT, "Y - Y(0)"),), ("Y", "y_drift")),
    Panel("lateral speed vY [m/s]", (Series("vY", "vY"),), ("vy_touchdown", "v_tangential_touchdown")),
    Panel(
        "roll phi (solid), slope alpha (dashed), its estimate (dotted) [deg]",
        (Series("phi_deg", "phi"), Series("alpha_deg", "alpha", "--"), Series("alpha_est_deg", "alpha_est", ":")),
        ("phi", "alpha", "meas_phi", "phi_touchdown_deg", "max_abs_phi_deg"),
    ),
    Panel("roll error phi - alpha [deg]", (Series("roll_error_deg", "phi - alpha"),), ("roll_error_touchdown_deg",)),
    Panel(
        "thrust u1 [N]: commanded (solid), applied (dashed)",
        (Series("u1", "u1 commanded"), Series("u1_applied", "u1 applied", "--")),
    ),
    Panel(
        "roll moment u2 [N.m]: commanded (solid), applied (dashed)",
        (Series("u2", "u2 commanded"), Series("u2_applied", "u2 applied", "--")),
    ),
)
EVENTS = {
    "roll_engaged": ("roll engaged", "tab:orange"),
    "drift_engaged": ("drift engaged", "tab:purple"),
    "touchdown": ("touchdown", "tab:red"),
    "abort": ("abort", "tab:brown"),
}
"""Trace events marked on every panel (legend on the first): event -> (label, colour)."""


def plot_signals(trace: Trace) -> dict[str, np.ndarray]:
    """The columns the panels draw: the trace's, the derived ones it lacks, and the drift Y - Y(0)."""
    return signal_columns(trace.columns)


def panel_of(verdict: Verdict, hint: str = "", checked: Sequence[CheckedSignal] = ()) -> int | None:
    """Index of the panel showing the signal the requirement checks (else that ``hint`` or the reason names)."""
    names = [name for panel in PANELS for name in panel.signals]
    for signal in (s for c in checked for s in c.signals):
        if signal in names:
            return _panel_index(signal)
    for text in (hint, verdict.reason):
        signal = mentioned_signal(text, names)
        if signal is not None:
            return _panel_index(signal)
    return None


def _panel_index(signal: str) -> int:
    return next(i for i, panel in enumerate(PANELS) if signal in panel.signals)


DISTURBANCE_AXES: dict[str, tuple[str, tuple[Series, ...]]] = {
    "u1": (
        "u1 [N]: commanded, applied (dashed); F_dist_Z ⋯, F_dist_Y -· (right)",
        (Series("F_dist_Z", "F_dist_Z", ":"), Series("F_dist_Y", "F_dist_Y", "-.")),
    ),
    "u2": ("u2 [N.m]: commanded, applied (dashed); M_dist ⋯ (right)", (Series("M_dist", "M_dist", ":"),)),
}
"""The disturbance inputs of a disturbed landing, on a right-hand axis (ticks inside) of the command panel of the
same unit: panel signal -> (the panel's label while it shows them, lines). Made on the first disturbed trace only
(the other plots stay as they were, pixel for pixel)."""
_DISTURBANCE_COLOUR = "tab:purple"

_MARKER_LABEL = {"fontsize": 8, "color": "#a00000", "annotation_clip": False, "zorder": 6,
                 "bbox": {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85}}  # fmt: skip


class ScenarioPlotter:
    """A reusable figure with every line and marker in place; :meth:`plot` fills it with one trace."""

    def __init__(self, dpi: int = 72) -> None:
        self._dpi = dpi
        self._fig = Figure(figsize=(13, 12.5))
        FigureCanvasAgg(self._fig)
        self._fig.subplots_adjust(left=0.07, right=0.985, top=0.9, bottom=0.05, hspace=0.5, wspace=0.17)
        self._axes = list(self._fig.subplots(5, 2, sharex=True).ravel())
        self._title = self._fig.suptitle("", x=0.07, ha="left", fontsize=13, fontweight="bold")
        self._info = self._fig.text(0.07, 0.955, "", va="top", ha="left", fontsize=9, family="monospace")
        self._lines = [
            [ax.plot([], [], s.style, lw=1.3, label=s.label)[0] for s in panel.series]
            for ax, panel in zip(self._axes, PANELS, strict=True)
        ]
        self._events = [
            {name: ax.axvline(0, color=colour, lw=1.0, ls=":", label=label) for name, (label, colour) in EVENTS.items()}
            for ax in self._axes
        ]
        self._fig.legend(handles=list(self._events[0].values()), loc="upper right", ncol=4, fontsize=9,
                         frameon=False, bbox_to_anchor=(0.985, 0.995))  # fmt: skip
        y2_ax = self._axes[_panel_index("y2")]
        self._band = [y2_ax.axhline(0, color="0.45", lw=0.9, ls="--", label=label) for label in ("±epsilon_y", "_b")]
        self._labels = []
        for ax, panel in zip(self._axes, PANELS, strict=True):
            self._labels.append(ax.text(0.0, 1.03, panel.ylabel, transform=ax.transAxes, fontsize=10, ha="left",
                                        va="bottom"))  # fmt: skip
            ax.grid(True, lw=0.3)
            ax.locator_params(nbins=5)
            ax.set_ymargin(0.12)
            ax.tick_params(labelsize=8)
        for ax in self._axes[-2:]:
            ax.set_xlabel("t [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
        lean(self._axes)
        self._inputs: list[tuple[Axes, list[Line2D], tuple[Series, ...]]] | None = None
        """The disturbance axes (:data:`DISTURBANCE_AXES`), made on the first disturbed trace."""

    def _disturbance_axes(self) -> list[tuple[Axes, list[Line2D], tuple[Series, ...]]]:
        if self._inputs is None:
            self._inputs = []
            for signal, (_, series) in DISTURBANCE_AXES.items():
                host = self._axes[_panel_index(signal)]
                twin = host.twinx()
                host.yaxis.set_tick_params(which="major", tick1On=False)  # (twinx turned them on: lean draws them)
                lines = [twin.plot([], [], s.style, lw=1.2, color=_DISTURBANCE_COLOUR)[0] for s in series]
                twin.tick_params(labelsize=8, colors=_DISTURBANCE_COLOUR, direction="in", pad=-4)
                for label in twin.get_yticklabels():
                    label.set_horizontalalignment("right")
                twin.set_ymargin(0.12)
                lean([twin])
                self._inputs.append((twin, lines, series))
        return self._inputs

    def _set_disturbances(self, t: np.ndarray, cols: Mapping[str, np.ndarray]) -> None:
        """The disturbance lines of a disturbed trace on their right-hand axes, the panels' labels saying so
        (hidden and the labels back for the others)."""
        disturbed = any(s.signal in cols for _, series in DISTURBANCE_AXES.values() for s in series)
        if not disturbed and self._inputs is None:
            return
        for (signal, (label, _)), (twin, lines, series) in zip(DISTURBANCE_AXES.items(), self._disturbance_axes(),
                                                                strict=True):  # fmt: skip
            index = _panel_index(signal)
            self._labels[index].set_text(label if disturbed else PANELS[index].ylabel)
            twin.set_visible(disturbed)
            for line, s in zip(lines, series, strict=True):
                line.set_data((t, cols[s.signal]) if disturbed and s.signal in cols else ([], []))
            if disturbed:
                twin.relim()
                twin.autoscale_view()

    def plot(self, trace: Trace, path: str | Path, verdicts: Iterable[Verdict] = (),
             hints: Mapping[str, str] | None = None,
             checks: Mapping[str, Sequence[CheckedSignal]] | None = None) -> Path:  # fmt: skip
        """Draw ``trace`` (and markers for the failed ``verdicts``) into the PNG at ``path``."""
        cols = plot_signals(trace)
        t = trace.t
        for lines, panel in zip(self._lines, PANELS, strict=True):
            for line, series in zip(lines, panel.series, strict=True):
                present = series.signal in cols
                line.set_visible(present)
                line.set_data((t, cols[series.signal]) if present else ([], []))
        self._set_events(trace.events)
        self._set_disturbances(t, cols)
        eps = trace.info.epsilon_y_per_s
        for line, sign in zip(self._band, (1, -1), strict=True):
            line.set_visible(eps is not None)
            line.set_ydata([sign * (eps or 0.0)] * 2)
        failed = [v for v in verdicts if not v.passed]
        transient = self._mark(failed, cols, hints or {}, checks or {})
        self._info.set_text(_info_text(trace, failed))
        self._title.set_text(f"{trace.info.scenario_id}   (end: {trace.metrics.get('end_reason')})")
        for ax in self._axes:
            ax.relim(visible_only=True)
            ax.autoscale_view()
        if len(t) > 1:
            self._axes[0].set_xlim(t[0], t[-1])
        out = save_png(self._fig, path, self._dpi)
        for artist in transient:
            artist.remove()
        return out

    def _set_events(self, events: Mapping[str, float | None]) -> None:
        for per_axis in self._events:
            for name, line in per_axis.items():
                t_event = events.get(name)
                line.set_visible(t_event is not None)
                line.set_xdata([t_event or 0.0] * 2)

    def _mark(self, failed: list[Verdict], cols: Mapping[str, np.ndarray], hints: Mapping[str, str],
              checks: Mapping[str, Sequence[CheckedSignal]]) -> list[Artist]:  # fmt: skip
        """Crosses at t_worst_s on the panel of each failed verdict's checked signal, and its limits as dashed lines
        (red for a must, orange for a should) where the panel shows that very signal (vZ's +-0.5 m/s for
        LND-TD-001); returns the artists."""
        drawn: list[Artist] = []
        stacked: dict[int, int] = {}
        t_end = float(cols["t"][-1]) if len(cols["t"]) else 0.0
        for v in failed:
            index = panel_of(v, hints.get(v.requirement_id, ""), checks.get(v.requirement_id, ()))
            signal = None if index is None else PANELS[index].series[0].signal
            if v.t_worst_s is None or signal not in cols:
                continue
            ax = self._axes[index]
            for checked in checks.get(v.requirement_id, ()):
                if checked.label == signal:  # (a derived signal's limit is not this panel's)
                    colour = "red" if v.severity == "must" else "tab:orange"  # must / should limits apart
                    drawn += [ax.axhline(limit, color=colour, lw=0.8, ls="--", zorder=4)
                              for limit in (checked.lower, checked.upper) if limit is not None]  # fmt: skip
            y = float(np.interp(v.t_worst_s, cols["t"], cols[signal]))
            drawn += ax.plot([v.t_worst_s], [y], "X", color="red", ms=9, mec="k", mew=0.8, zorder=5)
            level = stacked.get(index, 0)
            stacked[index] = level + 1
            right = v.t_worst_s > 0.6 * t_end
            label = ax.annotate(
                v.requirement_id,
                (v.t_worst_s, y),
                xytext=(-6 if right else 6, 6 + 12 * level),
                textcoords="offset points",
                ha="right" if right else "left",
                **_MARKER_LABEL,
            )
            drawn.append(label)
        return drawn


def _info_text(trace: Trace, failed: list[Verdict]) -> str:
    m = trace.metrics
    ids = ", ".join(v.requirement_id for v in failed) or "none"
    if not m.get("touchdown") and m.get("end_detail"):  # no touchdown to describe: why the flight ended
        first = f"no touchdown: {m.get('end_detail')}"
    else:
        first = (f"touchdown {m.get('touchdown')} at t = {_num(m.get('t_touchdown'))} s: vZ "
                 f"{_num(m.get('vz_touchdown'))} m/s, vY {_num(m.get('vy_touchdown'))} m/s, roll error "
                 f"{_num(m.get('roll_error_touchdown_deg'))} deg, drift {_num(m.get('y_drift'))} m")  # fmt: skip
    return f"{first}\nfailed ({len(failed)}): {ids}"


def _num(value: object) -> str:
    if value is None:
        return "n/a"
    return f"{value:.3g}" if isinstance(value, float | int) and not isinstance(value, bool) else str(value)
