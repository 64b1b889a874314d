"""The co-simulation master: steps a plant FMU and a controller component together at a fixed communication step.

Per control period k (t_k = t0 + k * step_s, never accumulated): read the plant outputs, pass them through the
sensor layer, call the controller, set u1/u2, doStep(t_k, step_s). The controller's first command is set during
initialisation, so lagged actuators start at it. Stop conditions: touchdown, time limit, non-finite values,
leaving the envelope, FMI error (``end_reason`` one of :data:`END_REASONS`). Whatever was computed before a stop is
kept in the trace.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from typing import Any

import numpy as np

from slopeland.controller import make_controller
from slopeland.controller.base import Controller, Measurements
from slopeland.errors import ConfigError
from slopeland.verification.fmu_adapter import FMIStepError
from slopeland.verification.mapping import REAL_OUTPUTS, PlantBinding
from slopeland.verification.metrics import compute_metrics
from slopeland.verification.plant import IDX, Plant
from slopeland.verification.scenario import Scenario
from slopeland.verification.sensors import SensorLayer, is_ideal
from slopeland.verification.trace import Trace

END_REASONS = ("touchdown", "time_limit", "non_finite", "envelope", "fmi_error")
MEASUREMENT_COLUMNS = (
    "meas_div_L",
    "meas_div_R",
    "meas_ventral_flow",
    "meas_phi",
    "meas_omega",
    "meas_h",
    "meas_alpha",
)
_TOP_TO_PARAMS = {
    "slope_deg": ("alpha", "Z0"),
    "h0_m": ("Z0",),
    "Y0_m": ("Y0", "Z0"),
    "phi0_deg": ("phi0",),
    "vY0_mps": ("vY0",),
    "vZ0_mps": ("vZ0",),
    "omega0_dps": ("omega0",),
}


def controller_for(scenario: Scenario) -> Controller:
    """The scenario's controller, configured with its settings and the scenario setpoint."""
    settings = {**scenario.controller_settings, "setpoint_per_s": scenario.setpoint_per_s}
    return make_controller(scenario.controller_name, settings)


def check_parameters_reachable(scenario: Scenario, binding: PlantBinding) -> None:
    """Raise ConfigError when the scenario explicitly sets a contract parameter the plant cannot take.

    Slope, camera offset and contact height need no plant parameter when the runner computes the camera
    geometry or the touchdown itself (plants without divergence or contact outputs).
    """
    explicit = set(scenario.plant)
    for key, names in _TOP_TO_PARAMS.items():
        if key in scenario.data:
            explicit.update(names)
    handled_by_runner = set()
    if binding.derived_geometry or not binding.has_contact:
        handled_by_runner.update({"alpha", "b_c"})
    if not binding.has_contact:
        handled_by_runner.add("h_contact")
    unreachable = sorted(n for n in explicit if not binding.has(n) and n not in handled_by_runner)
    if unreachable:
        raise ConfigError(
            f"scenario {scenario.id}: the plant {binding.fmu_path.name} has no mapped parameter for "
            f"{', '.join(unreachable)} (set by the scenario); add them to the mapping file or remove them"
        )


def controller_settings(ctrl: Controller) -> dict[str, Any]:
    """The controller's complete resolved settings when it exposes a dataclass ``config`` (ours do), else {}."""
    config = getattr(ctrl, "config", None)
    return dataclasses.asdict(config) if dataclasses.is_dataclass(config) else {}


def run_scenario(scenario: Scenario, plant: Plant, controller: Controller | None = None) -> Trace:
    """Fly one landing; return its trace (columns, events, metrics). Never raises for a failed landing."""
    ctrl = controller if controller is not None else controller_for(scenario)
    params = scenario.plant_parameters()
    check_parameters_reachable(scenario, plant.binding)
    fmu_params = {n: v for n, v in params.items() if plant.binding.has(n)}
    n_max, dt, t0 = scenario.n_steps, scenario.step_s, 0.0
    sensors = None if is_ideal(scenario.sensors) else SensorLayer(scenario.sensors, dt, n_max, scenario.seed)
    lim = scenario.limits
    phi_lim = math.radians(lim["max_abs_phi_deg"])
    drift_lim, h_lim = lim["max_abs_drift_m"], lim["max_height_m"]

    rows = np.empty((n_max + 1, len(REAL_OUTPUTS)))
    meas_rows: list[tuple[float, ...]] = []
    cmd_rows: list[tuple[float, float]] = []
    sig_rows: list[tuple[float, ...]] = []
    m = Measurements()
    vals = plant.values
    iY, iphi, ih = IDX["Y"], IDX["phi"], IDX["h"]
    iL, iR, iV, iom = IDX["div_L"], IDX["div_R"], IDX["ventral_flow"], IDX["omega"]
    end_reason, detail, touchdown = "time_limit", "", False
    k = 0
    wall0 = time.perf_counter()
    try:
        plant.begin(fmu_params, params["alpha"], params["b_c"], params["h_contact"], t0)
        touchdown = plant.read(t0)
        vals = plant.values
        Y0 = vals[iY]
        alpha = params["alpha"]
        _measure(sensors, 0, t0, vals, alpha, m, iL, iR, iV, iphi, iom, ih)
        ctrl.reset(t0, m)
        u1, u2 = ctrl.step(t0, m)
        finite = math.isfinite(u1) and math.isfinite(u2)
        if finite:  # checked before the FMU sees them: a non-finite command is the controller's failure
            plant.set_inputs(u1, u2)
        plant.end_initialization()
        touchdown = plant.read(t0)
        rows[0] = plant.values_np
        meas_rows.append((m.div_L, m.div_R, m.ventral_flow, m.phi, m.omega, m.h, m.alpha))
        cmd_rows.append((u1, u2))
        sig_rows.append(ctrl.signal_values())
        if not (finite or touchdown):
            end_reason, detail = "non_finite", f"controller returned u1 = {u1}, u2 = {u2} at t = {t0:g} s"
        while finite and not touchdown and k < n_max:
            plant.do_step(t0 + k * dt, dt)
            k += 1
            t = t0 + k * dt
            touchdown = plant.read(t)
            rows[k] = plant.values_np
            phi, h, Y = vals[iphi], vals[ih], vals[iY]
            if not (abs(phi) <= phi_lim and abs(Y - Y0) <= drift_lim and h <= h_lim):
                end_reason, detail = _envelope_reason(phi, h, Y - Y0, lim)
                _measure(sensors, k, t, vals, alpha, m, iL, iR, iV, iphi, iom, ih)
                meas_rows.append((m.div_L, m.div_R, m.ventral_flow, m.phi, m.omega, m.h, m.alpha))
                cmd_rows.append((u1, u2))
                sig_rows.append(ctrl.signal_values())
                break
            _measure(sensors, k, t, vals, alpha, m, iL, iR, iV, iphi, iom, ih)
            u1, u2 = ctrl.step(t, m)
            meas_rows.append((m.div_L, m.div_R, m.ventral_flow, m.phi, m.omega, m.h, m.alpha))
            cmd_rows.append((u1, u2))
            sig_rows.append(ctrl.signal_values())
            if not touchdown:
                if not (math.isfinite(u1) and math.isfinite(u2)):
                    end_reason, detail = "non_finite", f"controller returned u1 = {u1}, u2 = {u2} at t = {t:g} s"
                    break
                plant.set_inputs(u1, u2)
        if touchdown:
            end_reason = "touchdown"
    except FMIStepError as exc:
        end_reason, detail = "fmi_error", str(exc)
    wall_s = time.perf_counter() - wall0
    contact = plant.contact_values() if touchdown else None
    with contextlib.suppress(FMIStepError):  # the run's reason is already recorded
        plant.terminate()
    return _assemble_trace(scenario, ctrl, params, rows, meas_rows, cmd_rows, sig_rows, dt, t0,
                           end_reason, detail, contact, wall_s)  # fmt: skip


def _measure(sensors: SensorLayer | None, k: int, t: float, vals: Any, alpha: float, m: Measurements,
             iL: int, iR: int, iV: int, iphi: int, iom: int, ih: int) -> None:  # fmt: skip
    """Fill the controller's measurements of step k (time t) from the plant row (ideal or through the sensors)."""
    if sensors is None:
        m.frame_time_s = t
        m.new_frame = True
        m.div_L = vals[iL]
        m.div_R = vals[iR]
        m.ventral_flow = vals[iV]
        m.phi = vals[iphi]
        m.omega = vals[iom]
        m.h = vals[ih]
        m.alpha = alpha
    else:
        sensors.measure(k, vals[iL], vals[iR], vals[iV], vals[iphi], vals[iom], vals[ih], alpha, m)


def _envelope_reason(phi: float, h: float, drift: float, lim: dict[str, float]) -> tuple[str, str]:
    if not (math.isfinite(phi) and math.isfinite(h) and math.isfinite(drift)):
        return "non_finite", f"plant outputs not finite (phi = {phi}, h = {h}, Y - Y0 = {drift})"
    if abs(phi) > math.radians(lim["max_abs_phi_deg"]):
        return "envelope", f"|phi| = {math.degrees(abs(phi)):.1f} deg > {lim['max_abs_phi_deg']:g} deg"
    if abs(drift) > lim["max_abs_drift_m"]:
        return "envelope", f"|Y - Y0| = {abs(drift):.1f} m > {lim['max_abs_drift_m']:g} m"
    return "envelope", f"h = {h:.1f} m > {lim['max_height_m']:g} m"


def _first_time(t: np.ndarray, flag: np.ndarray | None) -> float | None:
    if flag is None:
        return None
    on = np.flatnonzero(flag > 0.5)
    return float(t[on[0]]) if on.size else None


def _assemble_trace(
    scenario: Scenario,
    ctrl: Controller,
    params: dict[str, float],
    rows: np.ndarray,
    meas_rows: list[tuple[float, ...]],
    cmd_rows: list[tuple[float, float]],
    sig_rows: list[tuple[float, ...]],
    dt: float,
    t0: float,
    end_reason: str,
    detail: str,
    contact: dict[str, float] | None,
    wall_s: float,
) -> Trace:
    n = len(cmd_rows)
    t = t0 + np.arange(n) * dt
    cols: dict[str, np.ndarray] = {"t": t}
    cols.update({name: rows[:n, i].copy() for i, name in enumerate(REAL_OUTPUTS)})
    contact_col = np.zeros(n)
    if contact is not None and n:
        contact_col[-1] = 1.0
    cols["contact"] = contact_col
    cols["setpoint"] = np.full(n, scenario.setpoint_per_s)
    cols["alpha"] = np.full(n, params["alpha"])
    meas = np.array(meas_rows, dtype=float).reshape(n, len(MEASUREMENT_COLUMNS))
    cols.update({name: meas[:, i] for i, name in enumerate(MEASUREMENT_COLUMNS)})
    cmds = np.array(cmd_rows, dtype=float).reshape(n, 2)
    cols["u1"], cols["u2"] = cmds[:, 0], cmds[:, 1]
    names = tuple(ctrl.signal_names)
    sigs = np.array(sig_rows, dtype=float).reshape(n, len(names))
    for i, name in enumerate(names):
        if name not in cols:  # a user's controller cannot shadow the standard columns
            cols[name] = sigs[:, i]
    y1 = cols["y1"] if "y1" in names else 0.5 * (cols["meas_div_R"] + cols["meas_div_L"])  # eq:output
    cols["phi_deg"] = np.degrees(cols["phi"])
    cols["alpha_deg"] = np.degrees(cols["alpha"])
    cols["roll_error_deg"] = cols["phi_deg"] - cols["alpha_deg"]
    cols["track_error"] = y1 - cols["setpoint"]
    events = {
        "roll_engaged": _first_time(t, cols.get("roll_engaged")),
        "drift_engaged": _first_time(t, cols.get("drift_engaged")),
        "touchdown": contact["t_contact"] if contact else None,
        "end": float(t[-1]) if n else None,
    }
    for name in getattr(ctrl, "event_names", ()):  # controller-declared events: first time their 0/1 signal is 1
        if name not in events:
            events[name] = _first_time(t, cols.get(name))
    data = dict(scenario.data)
    data["plant_parameters"] = dict(params)
    data["oracle"] = scenario.oracle_summary()
    data["controller_resolved"] = controller_settings(ctrl)
    trace = Trace(cols, events, {}, data)
    trace.metrics = compute_metrics(trace, params, end_reason, detail, contact, wall_s)
    return trace
