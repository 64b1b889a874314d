"""Rerun recordings of landings: one ``.rrd`` per scenario run, and opening them in the Rerun viewer.

A recording (application id ``slopeland``, recording id = scenario id) holds, on the timelines ``sim_time``
(duration) and ``step`` (sequence, the trace row):

- ``/plots/<key>``: the time series of :data:`recording_style.PLOTS` (h, hdot, y1 with theta*, y2 with the
  epsilon_y band, phi with alpha, u1 and u2 commanded and applied, ventral flow, local divergences; measured
  series only when the sensor layer made them differ from the truth), one multi-scalar entity per plot;
- ``/world/**``: the 2D scene (see :mod:`recording_scene`);
- ``/events/run`` and ``/events/verdicts``: text logs of the run's events and of each verdict, at its time;
- an embedded blueprint: the scene and the event log beside a grid of the plots.

Everything per step is sent as columns (``send_columns``), nothing is logged row by row, so writing costs a
few tens of milliseconds for thousands of steps. No viewer is spawned; safe to call from worker processes.
This module imports rerun at module level: import it lazily (the CLI does).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..cosim.trace import Trace, signal_columns
from ..monitors.checked import checked_signals
from ..monitors.requirements import Requirement
from ..monitors.verdict import Verdict
from ..outdir import replacing
from . import scene
from . import style as st

#: A text-log entry: (time [s], text, level).
TextEvent = tuple[float, str, str]


def write_recording(
    path: str | Path,
    trace: Trace,
    verdicts: Iterable[Verdict] = (),
    *,
    b_c_m: float,
    h_contact_m: float,
    epsilon_y_per_s: float | None = None,
    limits: Mapping[str, Sequence[LimitLine]] | None = None,
    application_id: str = st.APPLICATION_ID,
) -> Path:
    """Write one trace (and its verdicts) as a Rerun recording to ``path``; return the path.

    ``b_c_m`` is the camera offset from the body centre, ``h_contact_m`` the leg length below the cameras,
    ``epsilon_y_per_s`` the roll-engagement threshold drawn as a band around y2 (none when None), ``limits``
    horizontal lines per plot key (name, value): actuator limits and requirement thresholds (:func:`limit_lines`).
    A verdict without a time of worst value is logged at the end of the run.
    """
    with replacing(path) as tmp:
        _write(
            tmp,
            trace,
            verdicts,
            geometry=(b_c_m, h_contact_m),
            epsilon_y_per_s=epsilon_y_per_s,
            limits=limits or {},
            application_id=application_id,
        )
    return Path(path)


def _write(path: Path, trace: Trace, verdicts: Iterable[Verdict], *, geometry: tuple[float, float],
           epsilon_y_per_s: float | None, limits: Mapping[str, Sequence[LimitLine]],
           application_id: str) -> None:  # fmt: skip
    """The recording of :func:`write_recording` into ``path``, flushed and closed; ``geometry``: (b_c_m,
    h_contact_m)."""
    b_c_m, h_contact_m = geometry
    columns, t = trace.columns, trace.t
    scenario_id = trace.info.scenario_id
    signals = plot_signals(columns, epsilon_y_per_s)
    plots = present_plots(signals, limits)
    signals |= limit_signals(limits, len(t))
    Y_touchdown = touchdown_Y(trace)
    rec = rr.RecordingStream(application_id, recording_id=scenario_id)
    rec.save(path, default_blueprint=blueprint(plots, scene.visual_bounds(columns, b_c_m, Y_touchdown)))
    try:
        rec.send_recording_name(scenario_id)
        indexes = time_indexes(t, np.arange(len(t)))
        send_plots(rec, indexes, plots, signals)
        scene.log_static_scene(rec, columns, b_c_m=b_c_m, h_contact_m=h_contact_m)
        scene.send_path(rec, indexes, columns)
        scene.send_lander(rec, indexes, columns, b_c_m)
        send_touchdown(rec, trace, Y_touchdown, b_c_m)
        send_text_events(rec, st.RUN_EVENTS, t, run_events(trace))
        send_text_events(rec, st.VERDICT_EVENTS, t, verdict_events(verdicts, float(t[-1])))
    finally:
        rec.flush()
        rec.disconnect()


def record_trace(path: str | Path, trace: Trace, verdicts: Iterable[Verdict] = (), requirements: Sequence = ()) -> Path:
    """:func:`write_recording` with the geometry and thresholds the runner stored with the trace.

    The camera offset and contact height come from the trace's plant parameters (``trace.info``), the y2 band
    from the controller's resolved ``epsilon_y_per_s`` (none for a controller without one), the limit lines
    from the plant's actuator limits and the ``requirements`` (:func:`limit_lines`).
    """
    info = trace.info
    return write_recording(path, trace, verdicts, b_c_m=info.b_c_m, h_contact_m=info.h_contact_m,
                           epsilon_y_per_s=info.epsilon_y_per_s,
                           limits=limit_lines(requirements, info.plant_parameters))  # fmt: skip


class LimitLine(NamedTuple):
    """One horizontal limit line of a plot: its series name (the IDs that set it), value, colour."""

    name: str
    value: float
    colour: st.Rgb


def limit_lines(requirements: Iterable[Requirement], plant_parameters: Mapping[str, float]) -> dict[str, list]:
    """Plot key -> [:class:`LimitLine`]: actuator limits, and each requirement's constant limits on the plot of
    the signal it checks (:data:`style.PLOT_OF_SIGNAL`); one line per value, named by everything that sets it and
    coloured by the strongest of them (a must, else a should, else the actuator: :data:`style.LIMIT_COLORS`)."""
    requirements = list(requirements)
    found: dict[str, dict[float, list[str]]] = {}
    severity = {r.id: r.severity for r in requirements}
    for key, (parameter, signs) in st.ACTUATOR_LIMITS.items():
        if parameter in plant_parameters:
            for sign in (*signs, 0.0) if key == "u1" else signs:
                found.setdefault(key, {}).setdefault(sign * float(plant_parameters[parameter]), []).append(
                    "actuator")  # fmt: skip
    for requirement in requirements:
        for checked in checked_signals(requirement):
            key = next((st.PLOT_OF_SIGNAL[s] for s in checked.signals if s in st.PLOT_OF_SIGNAL), None)
            for value in (checked.lower, checked.upper):
                if key is not None and value is not None:
                    found.setdefault(key, {}).setdefault(float(value), []).append(requirement.id)

    def colour(names: list[str]) -> st.Rgb:
        kinds = {severity.get(n, "actuator") for n in names}
        return st.LIMIT_COLORS[next(k for k in ("must", "should", "actuator") if k in kinds)]

    return {key: [LimitLine(f"{' '.join(dict.fromkeys(names))} limit {value:g}", value, colour(names))
                  for value, names in sorted(values.items())] for key, values in found.items()}  # fmt: skip


def touchdown_Y(trace: Trace) -> float | None:
    """The body centre's Y at touchdown (None without one)."""
    t_touchdown = trace.events.get("touchdown")
    return None if t_touchdown is None else float(np.interp(t_touchdown, trace.t, trace.columns["Y"]))


def time_indexes(t_s: np.ndarray, steps: np.ndarray) -> list[rr.TimeColumn]:
    """The two timelines for rows at times ``t_s`` [s] with trace row numbers ``steps``."""
    return [rr.TimeColumn(st.SIM_TIME, duration=t_s), rr.TimeColumn(st.STEP, sequence=steps)]


def plot_signals(columns: Mapping[str, np.ndarray], epsilon_y_per_s: float | None) -> dict[str, np.ndarray]:
    """Trace columns plus derived signals, the drift and the epsilon_y band, minus copies (a measurement equal to
    the truth, a demand equal to the command)."""
    signals = signal_columns(columns)
    for shown, other in st.SHOWN_IF_DIFFERENT.items():
        if shown in signals and np.array_equal(signals[shown], signals.get(other), equal_nan=True):
            del signals[shown]
    if epsilon_y_per_s is not None:
        band = np.full(len(columns["t"]), abs(epsilon_y_per_s))
        signals |= {st.EPS_UPPER: band, st.EPS_LOWER: -band}
    return signals


def present_plots(signals: Mapping[str, np.ndarray],
                  limits: Mapping[str, Sequence[LimitLine]] | None = None) -> list[st.Plot]:  # fmt: skip
    """The plots restricted to the series whose signal exists (plots left without one are dropped), each with its
    limit lines appended (signals :func:`limit_signal`, their columns :func:`limit_signals`)."""
    plots = []
    for plot in st.PLOTS:
        series = tuple(s for s in plot.series if s.signal in signals)
        if not series:
            continue
        extra = tuple(st.Series(limit_signal(plot.key, i), line.name, line.colour, st.LIMIT_WIDTH)
                      for i, line in enumerate((limits or {}).get(plot.key, ())))  # fmt: skip
        plots.append(dataclasses.replace(plot, series=series + extra))
    return plots


def limit_signal(plot_key: str, index: int) -> str:
    """The signal name of the ``index``-th limit line of the plot ``plot_key``."""
    return f"limit:{plot_key}:{index}"


def limit_signals(limits: Mapping[str, Sequence[LimitLine]], n: int) -> dict[str, np.ndarray]:
    """The constant columns (``n`` rows) of the limit lines, plot key -> [:class:`LimitLine`], by
    :func:`limit_signal`."""
    return {limit_signal(key, i): np.full(n, float(line.value)) for key, lines in limits.items()
            for i, line in enumerate(lines)}  # fmt: skip


def send_plots(
    rec: rr.RecordingStream,
    indexes: Sequence[rr.TimeColumn],
    plots: Sequence[st.Plot],
    signals: Mapping[str, np.ndarray],
) -> None:
    """Per plot: the static series styling, then all rows of all its series in one ``send_columns``."""
    for plot in plots:
        styling = rr.SeriesLines(
            names=[s.name for s in plot.series],
            colors=[s.color for s in plot.series],
            widths=[s.width for s in plot.series],
        )
        rec.log(plot.entity, styling, static=True)
        values = np.column_stack([signals[s.signal] for s in plot.series]).astype(np.float64)
        scalars = rr.Scalars.columns(scalars=values.ravel()).partition(np.full(len(values), len(plot.series)))
        rec.send_columns(plot.entity, indexes=indexes, columns=scalars)


def send_touchdown(rec: rr.RecordingStream, trace: Trace, Y_touchdown: float | None, b_c_m: float) -> None:
    """The touchdown point (terrain below the body centre at ``Y_touchdown``, :func:`touchdown_Y`), at the touchdown
    time, when there was one."""
    if Y_touchdown is None:
        return
    t_touchdown = float(trace.events["touchdown"])
    indexes = time_indexes(np.array([t_touchdown]), np.array([nearest_row(trace.t, t_touchdown)]))
    scene.send_touchdown(rec, indexes, Y_touchdown, float(trace.columns["alpha"][0]), b_c_m)


def nearest_row(t_s: np.ndarray, time_s: float) -> int:
    """The trace row whose time is nearest to ``time_s``."""
    return int(np.argmin(np.abs(t_s - time_s)))


def _quantity(value: object, unit: str, fmt: str = "+.4g") -> str:
    return "n/a" if value is None else f"{value:{fmt}} {unit}"


def run_events(trace: Trace) -> list[TextEvent]:
    """Roll/drift engagement, an abort, touchdown (speeds, roll error) and the end of the run (reason), at their
    times.

    Events that never happened are left out; the end of the run is at the last row when its time is missing.
    """
    m = trace.metrics
    touchdown = (
        f"touchdown: vZ {_quantity(m.get('vz_touchdown'), 'm/s')}, "
        f"vY {_quantity(m.get('vy_touchdown'), 'm/s')}, "
        f"roll error {_quantity(m.get('roll_error_touchdown_deg'), 'deg')}"
    )
    texts = {
        "roll_engaged": "roll control engaged",
        "drift_engaged": "drift compensation engaged",
        "abort": "landing aborted by the controller",
        "touchdown": touchdown,
        "end": f"run ended: {m.get('end_reason') or 'reason unknown'}",
    }
    times = dict(trace.events)
    if times.get("end") is None:
        times["end"] = float(trace.t[-1])
    return [
        (float(times[key]), text, rr.TextLogLevel.INFO) for key, text in texts.items() if times.get(key) is not None
    ]


def verdict_level(verdict: Verdict) -> str:
    """INFO when passed; a failure is an ERROR for a "must" and a WARN otherwise."""
    if verdict.passed:
        return rr.TextLogLevel.INFO
    return rr.TextLogLevel.ERROR if verdict.severity == "must" else rr.TextLogLevel.WARN


def verdict_text(verdict: Verdict) -> str:
    """E.g. ``PASS TD-1 (must): margin +0.012 m/s``, with the reason appended when there is one."""
    outcome = "PASS" if verdict.passed else "FAIL"
    margin = _quantity(verdict.margin, verdict.unit)
    text = f"{outcome} {verdict.requirement_id} ({verdict.severity}): margin {margin}"
    return f"{text} — {verdict.reason}" if verdict.reason else text


def verdict_events(verdicts: Iterable[Verdict], t_end_s: float) -> list[TextEvent]:
    """One entry per verdict, at the time of its worst value (``t_end_s`` when it has none)."""
    return [(t_end_s if v.t_worst_s is None else v.t_worst_s, verdict_text(v), verdict_level(v)) for v in verdicts]


def send_text_events(rec: rr.RecordingStream, entity: str, t_s: np.ndarray, events: Sequence[TextEvent]) -> None:
    """Text-log entries at their times, the step timeline set to the nearest trace row."""
    if not events:
        return
    times = np.array([e[0] for e in events])
    steps = np.array([nearest_row(t_s, time) for time in times])
    texts = rr.TextLog.columns(text=[e[1] for e in events], level=[e[2] for e in events])
    rec.send_columns(entity, indexes=time_indexes(times, steps), columns=texts)


FOLLOW_HALF_M = 1.5
"""Half the width and height of the view that follows the lander [m] (its origin is the lander's frame)."""


def blueprint(plots: Sequence[st.Plot], bounds: tuple | None = None) -> rrb.Blueprint:
    """Scene (opening on ``bounds``: ((Y min, Y max), (Z min, Z max)), the last metres) above a view that follows
    the lander for the whole flight (its origin is the lander's frame, +-:data:`FOLLOW_HALF_M`), beside a grid of
    the plots in three columns (legends hidden), the event log across the whole width below; ``sim_time``
    selected. The body's path (``/world/path``) shows every point up to the time cursor, so it grows with time;
    the whole path (``/world/trajectory``) starts hidden. Side panels and the time panel's streams start
    collapsed (the time bar stays).
    """
    grows = rrb.VisibleTimeRanges([rrb.VisibleTimeRange(st.SIM_TIME, start=rrb.TimeRangeBoundary.infinite(),
                                                        end=rrb.TimeRangeBoundary.cursor_relative())])  # fmt: skip
    view_bounds = None
    if bounds is not None:
        (y0, y1), (z0, z1) = bounds
        view_bounds = rrb.VisualBounds2D(x_range=[y0, y1], y_range=[-z1, -z0])  # the view draws y downward
    overrides = {st.PATH: [grows], st.TRAJECTORY: [rrb.EntityBehavior(visible=False)]}
    scene_view = rrb.Spatial2DView(origin="/", contents=f"{st.WORLD}/**", name="landing scene (Y right, Z up)",
                                   visual_bounds=view_bounds, overrides=overrides)  # fmt: skip
    legend = rrb.PlotLegend(visible=False)  # (a legend covered up to half a panel: names show on hover, and the
    # selection panel turns it back on per view)
    charts = rrb.Grid(
        *(rrb.TimeSeriesView(origin=p.entity, name=p.title, plot_legend=legend) for p in plots), grid_columns=3
    )  # (3 columns: the panel titles fit)
    follow = rrb.Spatial2DView(origin=st.LANDER, contents=f"{st.WORLD}/**", name="following the lander",
                               visual_bounds=rrb.VisualBounds2D(x_range=[-FOLLOW_HALF_M, FOLLOW_HALF_M],
                                                                y_range=[-FOLLOW_HALF_M, FOLLOW_HALF_M]),
                               overrides=overrides)  # fmt: skip
    kinds = rrb.encodings.TextLogColumnKind
    columns = rrb.archetypes.TextLogColumns(text_log_columns=[
        rrb.encodings.TextLogColumn(kinds.EntityPath, visible=False), rrb.encodings.TextLogColumn(kinds.LogLevel),
        rrb.encodings.TextLogColumn(kinds.Body)])  # fmt: skip
    events = rrb.TextLogView(origin=st.EVENTS_ROOT, name="events and verdicts", columns=columns)
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(rrb.Vertical(scene_view, follow), charts, column_shares=[2, 3]), events, row_shares=[3, 2]
        ),  # (the log tall enough for a landing's must rows)
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=st.SIM_TIME, state="collapsed"),
    )
