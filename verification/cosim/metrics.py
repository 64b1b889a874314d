"""The metrics summary of one landing (what ``slopeland run --json`` prints and metric requirements check).

Values that do not exist for a run (no touchdown, roll never engaged) are None, never NaN.
``vz_touchdown``/``vy_touchdown`` are world-frame components; on a slope ``v_normal_touchdown`` (towards the
terrain, negative) and ``v_tangential_touchdown`` (along the slope, positive uphill) say how the feet meet it.
Touchdown values come from the plant's contact-instant outputs (exact instant located inside the FMU step) or,
for plants without contact outputs, from the runner's interpolation between communication points.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .trace import MetricValue, Trace


def _rmse(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else None


def _extreme(x: np.ndarray, reduce) -> float | None:
    """max/min over the finite samples (a run that ended non-finite keeps its last row), None when there are none."""
    finite = x[np.isfinite(x)]
    return float(reduce(finite)) if finite.size else None


def _finite_or_none(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


TOUCHDOWN_METRICS = ("vz_touchdown", "vy_touchdown", "v_normal_touchdown", "v_tangential_touchdown",
                     "phi_touchdown_deg")  # fmt: skip
"""Metrics of the touchdown state, None until there is one (in the order the summary lists them)."""


def compute_metrics(
    trace: Trace,
    params: dict[str, float],
    end_reason: str,
    detail: str,
    contact: dict[str, float] | None,
    wall_s: float,
) -> dict[str, MetricValue]:
    """Compute the metrics summary; ``contact`` holds the touchdown instant and state (None: no touchdown)."""
    c = trace.columns
    t_roll = trace.events.get("roll_engaged")
    metrics: dict[str, Any] = {
        "end_reason": end_reason,
        "end_detail": detail or None,
        "touchdown": contact is not None,
        "t_touchdown": _finite_or_none(contact["t_contact"]) if contact else None,
        **dict.fromkeys(TOUCHDOWN_METRICS),
        "alpha_deg": math.degrees(params["alpha"]),
        "roll_error_touchdown_deg": None,
        "other_foot_gap_m": None,
        "y_drift": None,
        "rmse_div": None,
        "rmse_y2": None,
        **_descent_metrics(trace),
        "t_roll_engaged": t_roll,
        "h_roll_engaged_m": None if t_roll is None else float(np.interp(t_roll, c["t"], c["h"])),
        "t_drift_engaged": trace.events.get("drift_engaged"),
        "max_abs_phi_deg": _extreme(np.abs(c["phi_deg"]), np.max),
        "max_u1_N": _extreme(c["u1"], np.max),
        "min_u1_N": _extreme(c["u1"], np.min),
        "max_abs_u2_Nm": _extreme(np.abs(c["u2"]), np.max),
        "steps": max(0, len(c["t"]) - 1),
        "wall_s": wall_s,
    }
    if contact is not None:
        metrics.update(_touchdown_metrics(trace, params, contact))
    return metrics


def _descent_metrics(trace: Trace) -> dict[str, float | None]:
    """Tracking over the descent (start to ``descent_end``) and the true height where the descent ends."""
    t_end = trace.events.get("descent_end")
    if t_end is None:
        return {"rmse_div_descent": None, "h_descent_end_m": None}
    c = trace.columns
    return {
        "rmse_div_descent": _rmse(c["track_error"][c["t"] < t_end]),
        "h_descent_end_m": float(np.interp(t_end, c["t"], c["h"])),
    }


def _touchdown_metrics(trace: Trace, params: dict[str, float], contact: dict[str, float]) -> dict[str, Any]:
    """The touchdown state in world and terrain frames, alignment, foot gap, drift, and the tracking RMSEs."""
    c = trace.columns
    t = c["t"]
    alpha_deg = math.degrees(params["alpha"])
    phi_td_deg = math.degrees(contact["phi_contact"])
    ca, sa = math.cos(params["alpha"]), math.sin(params["alpha"])
    vY, vZ = contact["vY_contact"], contact["vZ_contact"]
    before = t < contact["t_contact"]
    t_roll = trace.events.get("roll_engaged")
    rmse_y2 = None
    if t_roll is not None and "y2" in c:
        rmse_y2 = _rmse(c["y2"][before & (t >= t_roll)])
    return {
        "vz_touchdown": _finite_or_none(vZ),
        "vy_touchdown": _finite_or_none(vY),
        "v_normal_touchdown": _finite_or_none(vZ * ca - vY * sa),  # along the terrain normal (< 0: towards it)
        "v_tangential_touchdown": _finite_or_none(vY * ca + vZ * sa),  # along the slope (> 0: uphill)
        "phi_touchdown_deg": _finite_or_none(phi_td_deg),
        "roll_error_touchdown_deg": _finite_or_none(phi_td_deg - alpha_deg),
        "other_foot_gap_m": _finite_or_none(max(c["h_L"][-1], c["h_R"][-1]) - params["h_contact"]),
        "y_drift": _finite_or_none(contact["Y_contact"] - c["Y"][0]),
        "rmse_div": _rmse(c["track_error"][before]),
        "rmse_y2": rmse_y2,
    }
