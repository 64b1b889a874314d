"""The trace of one landing: named numpy columns sampled at the control period, events, metrics, run info.

Row k holds everything known at t_k = t0 + k * step_s: the plant outputs read after the doStep that ended at
t_k (row 0: after initialisation), the measurements the controller received (after the sensor layer), the
controller's internal signals and the commands it returned (applied over [t_k, t_k+1)).

The standard columns are declared once, here (:data:`COLUMNS`: name, unit, meaning); the runner assembles
them, the preflight checks requirement formulas against them (:data:`STANDARD_SIGNALS`), plots and recordings
read them. All are float64 (booleans as 0.0/1.0). Beside them the trace holds the controller's own signals
(whatever it lists in ``signal_names``; INDI: ``y1 y2 y3 nu1 ...``); a controller cannot shadow a standard
column. :func:`derived_columns` computes the derived ones from the others.

Events (time in s, or None when the event never happened): ``roll_engaged``, ``drift_engaged``, ``touchdown``,
``end``, any event the controller declares in ``event_names`` (the first sample where its 0/1 signal is 1, e.g.
``final_phase``), and ``descent_end``: the controller's ``final_phase`` when it declared and reached one, else
``touchdown`` (the end of the divergence-tracking descent that the tracking requirements judge).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...controller.outputs import divergence_outputs
from ...fmus.variables import BY_NAME
from ..jsondata import dumps
from .mapfile import DISTURBANCE_INPUTS
from .mapping import REAL_OUTPUTS

MetricValue = float | int | bool | str | None


@dataclass(frozen=True)
class Column:
    """One standard trace column: its name, unit and meaning (the group says where it comes from)."""

    name: str
    unit: str
    meaning: str
    group: str  # "time" | "plant" | "scenario" | "measurement" | "command" | "input" | "derived"


MEASUREMENT_COLUMNS: tuple[Column, ...] = (
    Column("meas_div_L", "1/s", "left local divergence given to the controller", "measurement"),
    Column("meas_div_R", "1/s", "right local divergence given to the controller", "measurement"),
    Column("meas_ventral_flow", "1/s", "ventral flow given to the controller", "measurement"),
    Column("meas_phi", "rad", "IMU roll angle given to the controller", "measurement"),
    Column("meas_omega", "rad/s", "IMU roll rate given to the controller", "measurement"),
    Column("meas_h", "m", "height source given to the controller (oracle)", "measurement"),
    Column("meas_alpha", "rad", "slope source given to the controller (oracle)", "measurement"),
)
DERIVED_COLUMNS: tuple[Column, ...] = (
    Column("phi_deg", "deg", "roll angle phi in degrees", "derived"),
    Column("alpha_deg", "deg", "terrain slope alpha in degrees", "derived"),
    Column("alpha_est_deg", "deg", "the controller's own slope estimate alpha_est in degrees (indi-flow)", "derived"),
    Column("roll_error_deg", "deg", "roll alignment error phi - alpha", "derived"),
    Column("track_error", "1/s", "divergence tracking error y1 - setpoint", "derived"),
    Column("y1", "1/s", "mean measured divergence (eq:output), unless the controller reports its own", "derived"),
    Column("y2", "1/s", "measured divergence difference (eq:output), unless the controller reports its own", "derived"),
    Column("u1_demand", "N", "thrust asked for before the controller's own saturation, else u1", "derived"),
    Column("u2_demand", "N.m", "roll moment asked for before the controller's saturation, else u2", "derived"),
)
#: Derived column -> (the controller signal it takes when present, the standard column otherwise).
DEMAND_SOURCES = {"u1_demand": ("u1_demand_N", "u1"), "u2_demand": ("u2_demand_Nm", "u2")}
COLUMNS: tuple[Column, ...] = (
    Column("t", "s", "time", "time"),
    *(Column(n, BY_NAME[n].unit, BY_NAME[n].description, "plant") for n in REAL_OUTPUTS),
    Column("contact", "", "1 on the touchdown row", "plant"),
    Column("setpoint", "1/s", "divergence setpoint theta*", "scenario"),
    Column("alpha", "rad", "terrain slope", "scenario"),
    *MEASUREMENT_COLUMNS,
    Column("u1", "N", "thrust command returned by the controller", "command"),
    Column("u2", "N.m", "roll moment command returned by the controller", "command"),
    *(
        Column(
            n,
            BY_NAME[n].unit,
            f"{BY_NAME[n].description.removesuffix(' (default 0)')}, held over the step; "
            "only in traces of scenarios with [inputs]",
            "input",
        )
        for n in DISTURBANCE_INPUTS
    ),
    *DERIVED_COLUMNS,
)
UNITS: dict[str, str] = {c.name: c.unit for c in COLUMNS}
"""Unit of every standard column."""
STANDARD_SIGNALS: frozenset[str] = frozenset(c.name for c in COLUMNS)
"""Every standard column name: the signals a requirement formula may use beside the controller's own."""


DRIFT = "drift_m"
"""The lateral drift Y - Y(0) [m]: a signal the plots and monitors show, not a trace column."""


def signal_columns(columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``columns``, the derived columns they lack (:func:`derived_columns`) and, when Y has rows, the drift
    Y - Y(0) as :data:`DRIFT`: every signal a plot or a check can show."""
    cols = dict(columns) | derived_columns(columns)
    if "Y" in cols and len(cols["Y"]):
        cols[DRIFT] = cols["Y"] - cols["Y"][0]
    return cols


def derived_columns(columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The derived columns of :data:`DERIVED_COLUMNS` that ``columns`` lacks and whose inputs it has.

    y1, y2 are `eq:output` of the measured divergences (a controller's own y1, y2 take precedence).
    """
    cols = dict(columns)
    if ("y1" not in cols or "y2" not in cols) and "meas_div_L" in cols and "meas_div_R" in cols:
        y1, y2 = divergence_outputs(cols["meas_div_L"], cols["meas_div_R"])
        cols.setdefault("y1", y1)
        cols.setdefault("y2", y2)
    for deg, rad in (("phi_deg", "phi"), ("alpha_deg", "alpha"), ("alpha_est_deg", "alpha_est")):
        if deg not in cols and rad in cols:
            cols[deg] = np.degrees(cols[rad])
    if "roll_error_deg" not in cols and "phi_deg" in cols and "alpha_deg" in cols:
        cols["roll_error_deg"] = cols["phi_deg"] - cols["alpha_deg"]
    if "track_error" not in cols and "y1" in cols and "setpoint" in cols:
        cols["track_error"] = cols["y1"] - cols["setpoint"]
    for name, (signal, command) in DEMAND_SOURCES.items():
        source = signal if signal in cols else command
        if name not in cols and source in cols:
            cols[name] = cols[source]
    return {k: v for k, v in cols.items() if k not in columns}


@dataclass(frozen=True)
class RunInfo:
    """What a landing was, typed: read from the trace's scenario data (which results.json and Parquet store)."""

    scenario_id: str
    controller_name: str
    setpoint_per_s: float
    plant_parameters: Mapping[str, float] = field(repr=False)
    controller_resolved: Mapping[str, Any] = field(repr=False)
    oracle: str = ""

    @classmethod
    def from_data(cls, data: Mapping[str, Any]) -> RunInfo:
        controller = data.get("controller") or {}
        return cls(
            scenario_id=str(data.get("id", "")),
            controller_name=str(controller.get("name", "")),
            setpoint_per_s=float(data.get("setpoint_per_s", -0.2)),
            plant_parameters=dict(data.get("plant_parameters") or {}),
            controller_resolved=dict(data.get("controller_resolved") or {}),
            oracle=str(data.get("oracle", "")),
        )

    @property
    def epsilon_y_per_s(self) -> float | None:
        """The controller's roll-engagement threshold on |y2| (None for a controller without one)."""
        value = self.controller_resolved.get("epsilon_y_per_s")
        return None if value is None else float(value)

    @property
    def b_c_m(self) -> float:
        """The plant's camera offset from the body centre [m]."""
        return float(self.plant_parameters["b_c"])

    @property
    def h_contact_m(self) -> float:
        """The plant's camera-to-foot height [m]."""
        return float(self.plant_parameters["h_contact"])


@dataclass(eq=False)
class Trace:
    """Columns of one run (equal length, ``t`` first), its events and its metrics summary."""

    columns: dict[str, np.ndarray]
    events: dict[str, float | None] = field(default_factory=dict)
    metrics: dict[str, MetricValue] = field(default_factory=dict)
    scenario: Mapping[str, Any] = field(default_factory=dict)

    @functools.cached_property
    def info(self) -> RunInfo:
        """The scenario data as a typed :class:`RunInfo`."""
        return RunInfo.from_data(self.scenario)

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return self.columns["t"]

    def __len__(self) -> int:
        return len(self.columns["t"])

    def window(self, t_start_s: float | None, t_end_s: float | None) -> Trace:
        """The rows with t_start_s <= t <= t_end_s (None = open end); events and metrics are kept."""
        t = self.t
        lo = 0 if t_start_s is None else int(np.searchsorted(t, t_start_s - 1e-12, side="left"))
        hi = len(t) if t_end_s is None else int(np.searchsorted(t, t_end_s + 1e-12, side="right"))
        cols = {k: v[lo:hi] for k, v in self.columns.items()}
        return Trace(cols, dict(self.events), dict(self.metrics), self.scenario)

    def to_parquet(self, path: str | Path) -> None:
        """Write the columns to Parquet, with events, metrics and scenario as JSON file metadata."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table(dict(self.columns))
        meta = {
            b"slopeland.events": dumps(self.events).encode(),
            b"slopeland.metrics": dumps(self.metrics).encode(),
            b"slopeland.scenario": dumps(self.scenario).encode(),
        }
        pq.write_table(table.replace_schema_metadata(meta), path)

    def to_csv(self, path: str | Path) -> None:
        """Write the columns to CSV (header row of column names, full float precision)."""
        names = list(self.columns)
        data = np.column_stack([self.columns[n] for n in names])
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")

    @classmethod
    def from_parquet(cls, path: str | Path) -> Trace:
        """Read a trace written by :meth:`to_parquet`."""
        import json

        import pyarrow.parquet as pq

        table = pq.ParquetFile(path).read()  # (read_table: the dataset layer, twice the time per trace)
        meta = table.schema.metadata or {}
        cols = {name: table.column(name).to_numpy() for name in table.column_names}
        return cls(
            cols,
            json.loads(meta.get(b"slopeland.events", b"{}")),
            json.loads(meta.get(b"slopeland.metrics", b"{}")),
            json.loads(meta.get(b"slopeland.scenario", b"{}")),
        )
