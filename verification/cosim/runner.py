"""The co-simulation master: steps a plant FMU and a controller component together at a fixed communication step.

Start-up, as the FMI standard intends: parameters, the controller's nominal command (:func:`initial_command`) set
during initialisation, exit initialisation, read the outputs (outputs read inside initialisation are not trusted:
many FMUs compute them only on leaving it), reset the controller on them and compute its first command, set it.
Lagged actuators therefore start at the nominal command and move to the first command with their own lag (a
start-up transient of one time constant; none for ideal actuators).

Per control period k (t_k = t0 + k * step_s, never accumulated): read the plant outputs, pass them through the
sensor layer, call the controller, set u1/u2, doStep(t_k, step_s). Stop conditions: touchdown, time limit,
non-finite values, leaving the envelope, FMI error (``end_reason`` one of :data:`END_REASONS`; a flight that runs
out its time after the controller's ``abort`` event ends as ``abort``). Whatever was computed before a stop is
kept in the trace.

A user's controller (``module:Class``) runs behind :class:`CheckedController`: an exception it raises, commands
that are not two numbers, or signal values that do not match its ``signal_names`` end the landing with
:class:`~slopeland.errors.ControllerError` (the scenario is errored, with the reason); the built-in controllers
run unwrapped.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import numbers
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from slopeland.errors import ConfigError, ControllerError, FMIStepError, ended_by, foreign_exit

from ...controller import CONTROLLERS, CommonConfig, make_controller
from ...controller.base import Controller, Measurements
from ..executors import mark_phase
from .flown import flown_parameters, parameters_of_keys
from .mapfile import DISTURBANCE_INPUTS
from .mapping import REAL_OUTPUTS, ROW_INDEX, PlantBinding
from .metrics import compute_metrics
from .plant import Plant
from .plausibility import contact_violation, step_violation
from .scenario import PARAMETERS_OF_KEY, Scenario
from .sensors import make_sensing
from .trace import MEASUREMENT_COLUMNS, Trace, derived_columns

END_REASONS = ("touchdown", "time_limit", "abort", "non_finite", "envelope", "fmi_error", "plant_contract")
"""How a run ends; ``plant_contract``: the plant broke a contract invariant (:mod:`.plausibility`): ERR."""
_I_Y, _I_PHI, _I_H = ROW_INDEX["Y"], ROW_INDEX["phi"], ROW_INDEX["h"]


def controller_for(scenario: Scenario) -> Controller:
    """The scenario's controller, configured with its settings and the scenario setpoint (user classes checked).

    A user's ``module:Class`` is imported and made here: call this only in the supervised child that flies the
    scenario (each phase is marked, so a worker the user's code kills or hangs says where).
    """
    settings = {**scenario.controller_settings, "setpoint_per_s": scenario.setpoint_per_s}
    name = scenario.controller_name
    if ":" not in name:
        return make_controller(name, settings, scenario.controller_search_dirs)
    ctrl = make_controller(name, settings, scenario.controller_search_dirs,
                           lambda when: mark_phase(f"controller {name!r}", when))  # fmt: skip
    try:
        return checked(ctrl, name)
    finally:
        mark_phase(None)


def _numbers(value: Any, count: int) -> tuple[float, ...] | None:
    """``value`` as ``count`` real numbers (a tuple, list or array of them; not a string), else None."""
    if isinstance(value, str | bytes):
        return None
    try:
        items = tuple(value)
    except TypeError:
        return None
    if len(items) != count or not all(isinstance(v, numbers.Real) for v in items):
        return None
    return items


class CheckedController:
    """A user's controller whose every call is checked; a failure raises ControllerError naming call and time."""

    def __init__(self, inner: Controller, name: str) -> None:
        self.inner = inner
        self.name = name
        names = getattr(inner, "signal_names", None)
        if not isinstance(names, tuple | list) or not all(isinstance(n, str) and n for n in names):
            raise ConfigError(f"controller {name!r}: signal_names must be a tuple of signal names (got {names!r})")
        self.signal_names = tuple(names)
        self.config = getattr(inner, "config", None)
        self.event_names = tuple(getattr(inner, "event_names", ()))
        if hasattr(inner, "initial_command"):
            self.initial_command = self._initial_command

    def _fail(self, call: str, t_s: float, problem: str) -> ControllerError:
        return ControllerError(f"controller {self.name!r}: {call} at t = {t_s:g} s {problem}")

    def _call(self, call: str, t_s: float, method: Any, *args: Any) -> Any:
        """``method(*args)``; an exception it raises (also ``sys.exit`` or its own ``KeyboardInterrupt``) becomes
        the ControllerError of ``call`` at ``t_s``."""
        try:
            return method(*args)
        except Exception as exc:
            raise self._fail(call, t_s, f"raised {type(exc).__name__}: {exc}") from None
        except BaseException as exc:
            if not foreign_exit(exc):
                raise
            raise self._fail(call, t_s, ended_by(exc)) from None

    def configure(self, settings: Mapping[str, Any]) -> None:
        self.inner.configure(settings)

    def _initial_command(self) -> tuple[float, float]:
        out = self._call("initial_command()", 0.0, self.inner.initial_command)
        commands = _numbers(out, 2)
        if commands is None:
            raise self._fail("initial_command()", 0.0, f"returned {out!r:.80}, expected (u1_N, u2_Nm)")
        return float(commands[0]), float(commands[1])

    def reset(self, t0_s: float, measurements: Measurements) -> None:
        self._t = t0_s
        self._call("reset()", t0_s, self.inner.reset, t0_s, measurements)

    def step(self, t_s: float, measurements: Measurements) -> tuple[float, float]:
        self._t = t_s
        out = self._call("step()", t_s, self.inner.step, t_s, measurements)
        commands = _numbers(out, 2)
        if commands is None:
            raise self._fail("step()", t_s, f"returned {out!r:.80}, expected a tuple (u1_N, u2_Nm) of two numbers")
        return float(commands[0]), float(commands[1])

    def signal_values(self) -> tuple[float, ...]:
        values = self._call("signal_values()", self._t, self.inner.signal_values)
        checked = _numbers(values, len(self.signal_names))
        if checked is None:
            size = f"{len(values)} values" if hasattr(values, "__len__") else repr(values)[:80]
            raise self._fail(
                "signal_values()", self._t, f"returned {size} for {len(self.signal_names)} signal_names (numbers)"
            )
        return checked


def checked(ctrl: Controller, name: str | None = None) -> Controller:
    """``ctrl`` itself for a built-in controller, else wrapped in :class:`CheckedController`."""
    if type(ctrl) in CONTROLLERS.values() or isinstance(ctrl, CheckedController):
        return ctrl
    return CheckedController(ctrl, name or f"{type(ctrl).__module__}:{type(ctrl).__qualname__}")


def check_plant_reaches(scenario: Scenario, binding: PlantBinding) -> None:
    """Raise ConfigError naming the scenario keys the user wrote that need a parameter the plant lacks, or one
    the mapping declares ``fixed`` (the plant keeps its own value), or a non-zero disturbance signal on an input
    the plant does not have."""
    unbound = [name for name, signal in scenario.inputs.items()
               if name in DISTURBANCE_INPUTS and signal.nonzero and not binding.has(name)]  # fmt: skip
    if unbound:
        raise ConfigError(f"scenario {scenario.id}: the plant {binding.fmu_path.name} has no disturbance input "
                          f"{', '.join(unbound)} for [inputs.{unbound[0]}]; map it in the mapping file or remove "
                          "the signal")  # fmt: skip
    keys = scenario.explicit_keys()
    fixed = {key: names for key in keys if (names := [n for n in PARAMETERS_OF_KEY[key] if n in binding.fixed])}
    if fixed:
        detail = "; ".join(f"{key} (sets {', '.join(names)})" for key, names in fixed.items())
        raise ConfigError(f"scenario {scenario.id}: {detail}: fixed in the mapping {binding.map_path} (the plant "
                          "keeps its own value); remove the key or the mapping's fixed = true")  # fmt: skip
    handled = binding.runner_parameters
    refused = {
        key: missing
        for key in keys
        if (missing := [n for n in PARAMETERS_OF_KEY[key] if not binding.has(n) and n not in handled])
    }
    if refused:
        detail = "; ".join(f"{key} (needs {', '.join(names)})" for key, names in refused.items())
        raise ConfigError(
            f"scenario {scenario.id}: the plant {binding.fmu_path.name} cannot take {detail}: it has no such "
            "parameter; map it in the mapping file or remove the key"
        )


def initial_command(ctrl: Controller, params: Mapping[str, float]) -> tuple[float, float]:
    """The command set during initialisation: the controller's ``initial_command()`` when it has one (ours: the
    thrust assumed at reset, ``u1_initial_N`` or the model's hover thrust, and no roll moment), else the plant's
    hover thrust m g and no roll moment."""
    own = getattr(ctrl, "initial_command", None)
    if own is not None:
        u1, u2 = own()
        return float(u1), float(u2)
    return params["m"] * params["g"], 0.0


def controller_settings(ctrl: Controller) -> dict[str, Any]:
    """The controller's complete resolved settings when it exposes a dataclass ``config`` (ours do), else {}."""
    config = getattr(ctrl, "config", None)
    if isinstance(config, CommonConfig):  # ours are flat (numbers, strings, booleans, None): no deep copy needed
        return {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    return dataclasses.asdict(config) if dataclasses.is_dataclass(config) else {}


class RowRecorder:
    """The rows of one run as they are produced: plant outputs, measurements, commands, controller signals."""

    def __init__(self, n_max: int) -> None:
        self.plant = np.empty((n_max + 1, len(REAL_OUTPUTS)))
        self._rows: list[tuple[float, ...]] = []
        self._signals: list[tuple[float, ...]] = []

    def __len__(self) -> int:
        return len(self._rows)

    def record(self, plant_row: np.ndarray, m: Measurements, u1: float, u2: float,
               signals: tuple[float, ...]) -> None:  # fmt: skip
        """Row k = len(self): the plant outputs read at t_k, what the controller got and what it returned."""
        self.plant[len(self._rows)] = plant_row
        self._rows.append((m.div_L, m.div_R, m.ventral_flow, m.phi, m.omega, m.h, m.alpha, u1, u2))
        self._signals.append(signals)

    def plant_columns(self) -> dict[str, np.ndarray]:
        """The plant outputs (contract order)."""
        return {name: self.plant[: len(self), i].copy() for i, name in enumerate(REAL_OUTPUTS)}

    def io_columns(self) -> dict[str, np.ndarray]:
        """The measurements the controller got and the commands it returned."""
        rows = np.array(self._rows, dtype=float).reshape(len(self), len(MEASUREMENT_COLUMNS) + 2)
        cols = {c.name: rows[:, i] for i, c in enumerate(MEASUREMENT_COLUMNS)}
        cols["u1"], cols["u2"] = rows[:, -2], rows[:, -1]
        return cols

    def signal_columns(self, signal_names: tuple[str, ...]) -> dict[str, np.ndarray]:
        """The controller's signals, in ``signal_names`` order."""
        signals = np.array(self._signals, dtype=float).reshape(len(self), len(signal_names))
        return {name: signals[:, i] for i, name in enumerate(signal_names)}


@dataclasses.dataclass
class End:
    """How a run ended: the reason, the touchdown state (None: no touchdown), the wall time of the loop."""

    reason: str = "time_limit"
    detail: str = ""
    touchdown: bool = False
    contact: dict[str, float] | None = None
    wall_s: float = 0.0


def run_scenario(scenario: Scenario, plant: Plant, controller: Controller | None = None) -> Trace:
    """Fly one landing; return its trace (columns, events, metrics). Never raises for a failed landing."""
    ctrl = checked(controller) if controller is not None else controller_for(scenario)
    params = scenario.plant_parameters()
    check_plant_reaches(scenario, plant.binding)
    recorder = RowRecorder(scenario.n_steps)
    end = End()
    user = isinstance(ctrl, CheckedController)
    if user:  # a worker that dies now: the user's code or the plant's
        mark_phase(f"worker (controller {ctrl.name!r} or the plant FMU)", "during the landing")
    wall0 = time.perf_counter()
    try:
        _fly(scenario, plant, ctrl, params, recorder, end)
    except FMIStepError as exc:
        end.reason, end.detail = "fmi_error", str(exc)
    except ControllerError:
        with contextlib.suppress(FMIStepError):
            plant.terminate()
        raise
    finally:
        if user:
            mark_phase(None)
    end.wall_s = time.perf_counter() - wall0
    return finish_landing(scenario, plant, ctrl, params, recorder, end)


def finish_landing(scenario: Scenario, plant: Plant, ctrl: Controller, params: dict[str, float], recorder: Any,
                   end: End) -> Trace:  # fmt: skip
    """After the last step of a landing (flown alone or in a batch): the contact values, the plant terminated,
    the trace assembled from ``recorder`` (a :class:`RowRecorder` or anything with its column methods), the
    parameters flown, and the plant contract's invariants checked on the trace."""
    end.contact = plant.contact_values() if end.touchdown else None
    with contextlib.suppress(FMIStepError):  # the run's reason is already recorded
        plant.terminate()
    trace = assemble_trace(scenario, ctrl, params, recorder, end)
    named = parameters_of_keys(scenario.explicit_keys())
    trace.scenario["plant_parameters_flown"] = flown_parameters(params, plant.flown, plant.binding, named)
    check_plausible(trace, plant, scenario.step_s, end)
    return trace


def check_plausible(trace: Trace, plant: Plant, step_s: float, end: End) -> None:
    """End the run as ``plant_contract`` when the finished trace breaks a contract invariant (:mod:`.plausibility`):
    a contact flag with both feet clear, or a step before contact whose positions disagree with their rates."""
    if end.reason == "fmi_error":
        return
    violation = contact_violation(plant.flag_gap_m, trace.t[-1] if len(trace) else 0.0) if end.touchdown else None
    rows = len(trace) - 1 if end.touchdown else len(trace)  # the touchdown row is the located contact row
    violation = violation or step_violation(trace.columns, step_s, rows)
    if violation is not None:
        trace.metrics["end_reason"], trace.metrics["end_detail"] = "plant_contract", violation


def _fly(scenario: Scenario, plant: Plant, ctrl: Controller, params: Mapping[str, float],
         recorder: RowRecorder, end: End) -> None:  # fmt: skip
    """The master loop: initialise, then read -> envelope -> measure -> control -> set -> doStep until a stop."""
    n_max, dt, t0 = scenario.n_steps, scenario.step_s, 0.0
    alpha = params["alpha"]
    sensing = make_sensing(scenario.sensors, dt, n_max, scenario.seed, alpha, scenario.sensor_schedules())
    lim = scenario.limits
    phi_lim, drift_lim, h_lim = math.radians(lim["max_abs_phi_deg"]), lim["max_abs_drift_m"], lim["max_height_m"]
    m = Measurements()
    disturbances = scenario.disturbance_table
    plant.begin(params, t0)
    if disturbances is not None:
        plant.set_disturbances(disturbances[0])
    plant.set_inputs(*initial_command(ctrl, params))
    plant.end_initialization()
    end.touchdown = plant.read(t0)
    vals, row = plant.values, plant.values_np
    Y0 = vals[_I_Y]
    sensing.measure(0, vals, m)
    ctrl.reset(t0, m)
    u1, u2 = ctrl.step(t0, m)
    recorder.record(row, m, u1, u2, ctrl.signal_values())
    finite = math.isfinite(u1) and math.isfinite(u2)
    if finite:  # checked before the FMU sees them: a non-finite command is the controller's failure
        plant.set_inputs(u1, u2)
    elif not end.touchdown:
        end.reason, end.detail = "non_finite", f"controller returned u1 = {u1}, u2 = {u2} at t = {t0:g} s"
    k = 0
    while finite and not end.touchdown and k < n_max:
        plant.do_step(t0 + k * dt, dt)
        k += 1
        t = t0 + k * dt
        end.touchdown = plant.read(t)
        phi, h, Y = vals[_I_PHI], vals[_I_H], vals[_I_Y]
        sensing.measure(k, vals, m)
        if not (abs(phi) <= phi_lim and abs(Y - Y0) <= drift_lim and h <= h_lim):
            end.reason, end.detail = envelope_reason(phi, h, Y - Y0, lim)
            recorder.record(row, m, u1, u2, ctrl.signal_values())
            return
        u1, u2 = ctrl.step(t, m)
        recorder.record(row, m, u1, u2, ctrl.signal_values())
        if not end.touchdown:
            if not (math.isfinite(u1) and math.isfinite(u2)):
                end.reason, end.detail = "non_finite", f"controller returned u1 = {u1}, u2 = {u2} at t = {t:g} s"
                return
            if disturbances is not None:
                plant.set_disturbances(disturbances[k])
            plant.set_inputs(u1, u2)
    if end.touchdown:
        end.reason = "touchdown"


def envelope_reason(phi: float, h: float, drift: float, lim: dict[str, float]) -> tuple[str, str]:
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


def assemble_trace(scenario: Scenario, ctrl: Controller, params: dict[str, float], recorder: RowRecorder,
                    end: End) -> Trace:  # fmt: skip
    """The trace of the recorded rows: standard columns, the controller's signals, derived columns, events."""
    n, contact = len(recorder), end.contact
    t = np.arange(n) * scenario.step_s
    contact_col = np.zeros(n)
    if contact is not None and n:
        contact_col[-1] = 1.0
    cols: dict[str, np.ndarray] = {"t": t, **recorder.plant_columns(), "contact": contact_col}
    cols |= {"setpoint": np.full(n, scenario.setpoint_per_s), "alpha": np.full(n, params["alpha"])}
    cols |= recorder.io_columns()
    disturbances = scenario.disturbance_table
    if disturbances is not None:  # the disturbance flown over each row's step (columns only where there is one)
        cols |= {name: disturbances[:n, j].copy() for j, name in enumerate(DISTURBANCE_INPUTS)}
    for name, column in recorder.signal_columns(tuple(ctrl.signal_names)).items():
        cols.setdefault(name, column)  # a user's controller cannot shadow the standard columns
    cols |= derived_columns(cols)
    events = {
        "roll_engaged": _first_time(t, cols.get("roll_engaged")),
        "drift_engaged": _first_time(t, cols.get("drift_engaged")),
        "touchdown": contact["t_contact"] if contact else None,
        "end": float(t[-1]) if n else None,
    }
    for name in getattr(ctrl, "event_names", ()):  # controller-declared events: first time their 0/1 signal is 1
        events.setdefault(name, _first_time(t, cols.get(name)))
    final_phase = events.get("final_phase")
    events["descent_end"] = final_phase if final_phase is not None else events["touchdown"]
    reason, detail = end.reason, end.detail
    if reason == "time_limit" and events.get("abort") is not None:  # an aborted landing that ran out its time
        reason, detail = "abort", f"the controller aborted the landing at t = {events['abort']:.2f} s"
    data = dict(scenario.data)
    data["plant_parameters"] = dict(params)
    data["oracle"] = scenario.oracle_summary()
    data["controller_resolved"] = controller_settings(ctrl)
    trace = Trace(cols, events, {}, data)
    trace.metrics = compute_metrics(trace, params, reason, detail, contact, end.wall_s)
    return trace
