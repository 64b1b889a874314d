"""The outputs of one landing (``slopeland run``): its human summary, its metrics as one JSON line, its trace
files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..cosim.trace import Trace
from ..jsondata import dumps

__all__ = ["RUN_FILES", "json_metrics", "save_trace", "summary_text"]


def json_metrics(metrics: dict[str, Any]) -> str:
    """One JSON object; non-finite floats become null (never NaN)."""
    return dumps(metrics)


def _fmt(value: Any, unit: str = "", digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}f}{unit}"
    return f"{value}{unit}"


def summary_text(trace: Trace, plant: Path) -> str:
    """The human summary of one landing."""
    m = trace.metrics
    info = trace.info
    lines = [
        f"scenario {info.scenario_id}: controller {info.controller_name}, setpoint {info.setpoint_per_s:g} 1/s, "
        f"slope {m['alpha_deg']:.1f} deg, plant {plant.name}",
        f"  {info.oracle}",
        f"  end: {m['end_reason']}" + (f" ({m['end_detail']})" if m.get("end_detail") else ""),
        f"  touchdown at t = {_fmt(m['t_touchdown'], ' s')}: vz {_fmt(m['vz_touchdown'], ' m/s')}, "
        f"vy {_fmt(m['vy_touchdown'], ' m/s')}, phi {_fmt(m['phi_touchdown_deg'], ' deg', 2)} "
        f"(error {_fmt(m['roll_error_touchdown_deg'], ' deg', 2)}), other foot {_fmt(m['other_foot_gap_m'], ' m')}",
        f"  drift {_fmt(m['y_drift'], ' m')}; RMSE y1 {_fmt(m['rmse_div'], ' 1/s', 4)}, "
        f"y2 {_fmt(m['rmse_y2'], ' 1/s', 4)}; roll engaged at t = {_fmt(m['t_roll_engaged'], ' s')} "
        f"(h = {_fmt(m['h_roll_engaged_m'], ' m')})",
        f"  {m['steps']} steps in {m['wall_s'] * 1e3:.1f} ms",
    ]
    own = [f"{name} = {'?' if e['value'] is None else format(e['value'], 'g')} ({e['source']})"
           for name, e in (trace.scenario.get("plant_parameters_flown") or {}).items()
           if e["source"] not in ("scenario", "default")]  # fmt: skip
    if own:
        lines.insert(3, f"  parameters the scenario does not set: {', '.join(own)}")
    return "\n".join(lines)


RUN_FILES = ("trace.parquet", "trace.csv", "metrics.json")
"""What ``run --out`` writes."""


def save_trace(trace: Trace, out_dir: Path) -> None:
    """Write :data:`RUN_FILES` into ``out_dir``."""
    from ..outdir import replacing, write_text

    with replacing(out_dir / "trace.parquet") as tmp:
        trace.to_parquet(tmp)
    with replacing(out_dir / "trace.csv") as tmp:
        trace.to_csv(tmp)
    write_text(out_dir / "metrics.json", json_metrics(trace.metrics) + "\n")
