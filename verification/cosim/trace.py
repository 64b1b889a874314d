"""The trace of one landing: named numpy columns sampled at the control period, events and metrics.

Row k holds everything known at t_k = t0 + k * step_s: the plant outputs read after the doStep that ended at
t_k (row 0: after initialisation), the measurements the controller received (after the sensor layer), the
controller's internal signals and the commands it returned (applied over [t_k, t_k+1)).

Standard columns (all float64, booleans as 0.0/1.0):
- time: ``t`` [s]
- plant truth: ``Y`` ``Z`` [m], ``phi`` [rad], ``vY`` ``vZ`` [m/s], ``omega`` [rad/s], ``h`` ``h_L`` ``h_R`` [m],
  ``hdot`` ``hdot_L`` ``hdot_R`` [m/s], ``div_L`` ``div_R`` ``ventral_flow`` [1/s],
  ``u1_applied`` [N], ``u2_applied`` [N.m], ``contact`` [0/1]
- scenario constants as columns: ``setpoint`` (theta*) [1/s], ``alpha`` [rad]
- measurements given to the controller: ``meas_div_L`` ``meas_div_R`` ``meas_ventral_flow`` [1/s],
  ``meas_phi`` [rad], ``meas_omega`` [rad/s], ``meas_h`` [m] (height source), ``meas_alpha`` [rad] (slope source)
- commands: ``u1`` [N], ``u2`` [N.m] (as returned by the controller)
- controller signals: whatever the controller lists in ``signal_names`` (INDI: ``y1`` ``y2`` ``y3`` ``nu1`` ...)
- derived, for requirements: ``phi_deg`` ``alpha_deg`` [deg], ``roll_error_deg`` (phi - alpha) [deg],
  ``track_error`` (y1 - setpoint) [1/s]

Events (time in s, or None when the event never happened): ``roll_engaged``, ``drift_engaged``, ``touchdown``, ``end``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.verification.jsondata import dumps

MetricValue = float | int | bool | str | None


@dataclass
class Trace:
    """Columns of one run (equal length, ``t`` first), its events and its metrics summary."""

    columns: dict[str, np.ndarray]
    events: dict[str, float | None] = field(default_factory=dict)
    metrics: dict[str, MetricValue] = field(default_factory=dict)
    scenario: Mapping[str, Any] = field(default_factory=dict)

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

        table = pq.read_table(path)
        meta = table.schema.metadata or {}
        cols = {name: table.column(name).to_numpy() for name in table.column_names}
        return cls(
            cols,
            json.loads(meta.get(b"slopeland.events", b"{}")),
            json.loads(meta.get(b"slopeland.metrics", b"{}")),
            json.loads(meta.get(b"slopeland.scenario", b"{}")),
        )
