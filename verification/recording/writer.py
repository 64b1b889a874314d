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

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from slopeland.verification.cosim.trace import Trace, derived_columns
from slopeland.verification.monitors.verdict import Verdict
from slopeland.verification.recording import scene
from slopeland.verification.recording import style as st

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
    application_id: str = st.APPLICATION_ID,
) -> Path:
    """Write one trace (and its verdicts) as a Rerun recording to ``path``; return the path.

    ``b_c_m`` is the camera offset from the body centre, ``h_contact_m`` the leg length below the cameras,
    ``epsilon_y_per_s`` the roll-engagement threshold drawn as a band around y2 (none when None).
    A verdict without a time of worst value is logged at the end of the run.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    columns, t = trace.columns, trace.t
    scenario_id = trace.info.scenario_id
    signals = plot_signals(columns, epsilon_y_per_s)
    plots = present_plots(signals)
    rec = rr.RecordingStream(application_id, recording_id=scenario_id)
    rec.save(path, default_blueprint=blueprint(plots))
    try:
        rec.send_recording_name(scenario_id)
        indexes = time_indexes(t, np.arange(len(t)))
        send_plots(rec, indexes, plots, signals)
        scene.log_static_scene(rec, columns, b_c_m=b_c_m, h_contact_m=h_contact_m)
        scene.send_lander(rec, indexes, columns, b_c_m)
        send_touchdown(rec, trace)
        send_text_events(rec, st.RUN_EVENTS, t, run_events(trace))
        send_text_events(rec, st.VERDICT_EVENTS, t, verdict_events(verdicts, float(t[-1])))
    finally:
        rec.flush()
        rec.disconnect()
    return path


def record_trace(path: str | Path, trace: Trace, verdicts: Iterable[Verdict] = ()) -> Path:
    """:func:`write_recording` with the geometry and threshold the runner stored with the trace.

    The camera offset and contact height come from the trace's plant parameters (``trace.info``), the y2 band
    from the controller's resolved ``epsilon_y_per_s`` (none for a controller without one).
    """
    info = trace.info
    return write_recording(path, trace, verdicts, b_c_m=info.b_c_m, h_contact_m=info.h_contact_m,
                           epsilon_y_per_s=info.epsilon_y_per_s)  # fmt: skip


def time_indexes(t_s: np.ndarray, steps: np.ndarray) -> list[rr.TimeColumn]:
    """The two timelines for rows at times ``t_s`` [s] with trace row numbers ``steps``."""
    return [rr.TimeColumn(st.SIM_TIME, duration=t_s), rr.TimeColumn(st.STEP, sequence=steps)]


def plot_signals(columns: Mapping[str, np.ndarray], epsilon_y_per_s: float | None) -> dict[str, np.ndarray]:
    """Trace columns plus derived signals and the epsilon_y band, minus measurements equal to their truth."""
    signals = dict(columns) | derived_columns(columns)
    for measured, truth in st.MEASURED_OF.items():
        if measured in signals and np.array_equal(signals[measured], signals.get(truth), equal_nan=True):
            del signals[measured]
    if epsilon_y_per_s is not None:
        band = np.full(len(columns["t"]), abs(epsilon_y_per_s))
        signals |= {st.EPS_UPPER: band, st.EPS_LOWER: -band}
    return signals


def present_plots(signals: Mapping[str, np.ndarray]) -> list[st.Plot]:
    """The plots restricted to the series whose signal exists; plots left without series are dropped."""
    plots = [
        dataclasses.replace(plot, series=tuple(s for s in plot.series if s.signal in signals)) for plot in st.PLOTS
    ]
    return [plot for plot in plots if plot.series]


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


def send_touchdown(rec: rr.RecordingStream, trace: Trace) -> None:
    """The touchdown point (terrain below the body centre), at the touchdown time, when there was one."""
    t_touchdown = trace.events.get("touchdown")
    if t_touchdown is None:
        return
    Y_touchdown = float(np.interp(t_touchdown, trace.t, trace.columns["Y"]))
    indexes = time_indexes(np.array([t_touchdown]), np.array([nearest_row(trace.t, t_touchdown)]))
    scene.send_touchdown(rec, indexes, Y_touchdown, float(trace.columns["alpha"][0]))


def nearest_row(t_s: np.ndarray, time_s: float) -> int:
    """The trace row whose time is nearest to ``time_s``."""
    return int(np.argmin(np.abs(t_s - time_s)))


def _quantity(value: object, unit: str, fmt: str = "+.4g") -> str:
    return "n/a" if value is None else f"{value:{fmt}} {unit}"


def run_events(trace: Trace) -> list[TextEvent]:
    """Roll/drift engagement, touchdown (speeds, roll error) and the end of the run (reason), at their times.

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


def blueprint(plots: Sequence[st.Plot]) -> rrb.Blueprint:
    """Scene above the event log on the left, a grid of the plots on the right, ``sim_time`` selected.

    The side panels and the streams of the time panel start collapsed (the time bar stays).
    """
    left = rrb.Vertical(
        rrb.Spatial2DView(origin="/", contents=f"{st.WORLD}/**", name="landing scene (Y right, Z up)"),
        rrb.TextLogView(origin=st.EVENTS_ROOT, name="events and verdicts"),
        row_shares=[3, 1],
    )
    charts = rrb.Grid(*(rrb.TimeSeriesView(origin=p.entity, name=p.title) for p in plots), grid_columns=3)
    return rrb.Blueprint(
        rrb.Horizontal(left, charts, column_shares=[2, 3]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=st.SIM_TIME, state="collapsed"),
    )
