"""Fly K landings in lockstep (issue 22's batched path, docs/batching.md): the runner's loop over arrays.

The same master loop as :func:`~slopeland.verification.cosim.runner.run_scenario` flies for one landing: read ->
envelope -> measure -> control -> set -> doStep until a stop. Here each stage is one call for all K landings:
the plant through :class:`~.batch_step.BatchStep` (one native call per step), the sensor layer through
:class:`~.sensor_batch.SensorBatch`, the controller through :mod:`slopeland.controller.lockstep`. Each landing
ends on its own (touchdown, time limit, envelope, non-finite values, an FMI error of its instance) and leaves
the batch while the others fly on; its trace is assembled as a landing flown alone is (``finish_landing``).

A batch is one group (:func:`group_key`): the same step size and controller, settings that differ only in
numbers, the same plant, which must be :attr:`~.plant.Plant.batchable` (for other plants and for users' own
controllers the landings fly one at a time). Each landing has its own FMU instance (``get_plants``). The wall
time a landing records is its share of the batch's (the loop's wall time over the landings flown).
"""

from __future__ import annotations

import contextlib
import functools
import os
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from slopeland.errors import FMIStepError, SlopelandError

from ...controller.config import CommonConfig
from ...controller.lockstep import LockstepController, LockstepIndi, LockstepPid, batch_key
from ..executors import mark_phase
from .batch_step import BatchStep
from .mapping import REAL_OUTPUTS, ROW_INDEX
from .plant import Plant
from .runner import End, check_parameters_reachable, envelope_reason, finish_landing
from .scenario import Scenario
from .sensor_batch import SensorBatch
from .trace import MEASUREMENT_COLUMNS, Trace

__all__ = ["LOCKSTEP_CONTROLLERS", "fly_lockstep", "group_key"]

LOCKSTEP_CONTROLLERS: dict[str, type[LockstepController]] = {"indi": LockstepIndi, "pid": LockstepPid}
"""The built-in controllers that fly in batches (the others, and users' own, one landing at a time)."""
STRAGGLERS = 4
"""A batch of K landings stops when this many (at most K // 8) or fewer still fly; those are flown again alone
from the start."""
_I_Y, _I_PHI, _I_H = ROW_INDEX["Y"], ROW_INDEX["phi"], ROW_INDEX["h"]
_MEASURED = tuple(c.name.removeprefix("meas_") for c in MEASUREMENT_COLUMNS)


def _config(scenario: Scenario) -> CommonConfig:
    """The scenario's controller settings with its setpoint, validated (the batched controllers take configs);
    parsed once per distinct settings in a process (a campaign's landings mostly share theirs)."""
    items = tuple(sorted(scenario.controller_settings.items()))  # (validated: numbers, strings, booleans)
    return _parsed(scenario.controller_name, items, scenario.setpoint_per_s)


@functools.lru_cache(maxsize=256)
def _parsed(name: str, items: tuple[tuple[str, Any], ...], setpoint_per_s: float) -> CommonConfig:
    """The frozen, validated config of controller ``name`` with settings ``items`` and the setpoint."""
    return LOCKSTEP_CONTROLLERS[name].config_type.from_settings({**dict(items), "setpoint_per_s": setpoint_per_s})


def group_key(scenario: Scenario) -> tuple[Any, ...] | None:
    """What a batch of ``scenario`` shares (step size, controller, its settings that are not numbers); None when
    the scenario flies alone (a controller without a batched form)."""
    if scenario.controller_name not in LOCKSTEP_CONTROLLERS:
        return None
    return (scenario.step_s, scenario.controller_name, batch_key(_config(scenario)))


class _Rows:
    """The rows of a batch as they are produced, one block per step over the K landings."""

    def __init__(self) -> None:
        self.plant: list[np.ndarray] = []
        self.io: list[tuple[np.ndarray, ...]] = []
        self.signals: list[tuple[np.ndarray, ...]] = []

    def record(self, rows: np.ndarray, m: Any, u1: np.ndarray, u2: np.ndarray, signals: tuple) -> None:
        """Row k of every landing: the plant outputs read at t_k, what the controller got and what it returned."""
        self.plant.append(rows.copy())
        self.io.append((*(getattr(m, name) for name in _MEASURED), u1, u2))
        self.signals.append(signals)

    def landings(self, counts: Sequence[int]) -> list[_LandingRows]:
        """Each landing's first ``counts[i]`` rows, as a RowRecorder gives them to the trace."""
        if not self.plant:
            return [_LandingRows(None, i, 0) for i in range(len(counts))]
        stacked = (np.stack(self.plant), np.array(self.io, dtype=float), np.array(self.signals, dtype=float))
        return [_LandingRows(stacked, i, n) for i, n in enumerate(counts)]


class _LandingRows:
    """Landing i's first ``n`` rows of a batch, with the column methods of :class:`~.runner.RowRecorder`."""

    def __init__(self, stacked: tuple[np.ndarray, np.ndarray, np.ndarray] | None, i: int, n: int) -> None:
        self._stacked, self._i, self._n = stacked, i, n

    def __len__(self) -> int:
        return self._n

    def _column(self, which: int, j: int) -> np.ndarray:
        if self._stacked is None:
            return np.empty(0)
        block = self._stacked[which]
        return (block[: self._n, self._i, j] if which == 0 else block[: self._n, j, self._i]).copy()

    def plant_columns(self) -> dict[str, np.ndarray]:
        return {name: self._column(0, j) for j, name in enumerate(REAL_OUTPUTS)}

    def io_columns(self) -> dict[str, np.ndarray]:
        cols = {c.name: self._column(1, j) for j, c in enumerate(MEASUREMENT_COLUMNS)}
        cols["u1"], cols["u2"] = self._column(1, len(_MEASURED)), self._column(1, len(_MEASURED) + 1)
        return cols

    def signal_columns(self, signal_names: tuple[str, ...]) -> dict[str, np.ndarray]:
        return {name: self._column(2, j) for j, name in enumerate(signal_names)}


class _Batch:
    """A batch in flight: the landings still flying, how each ended, the rows each has."""

    def __init__(self, scenarios: Sequence[Scenario], plants: Sequence[Plant]) -> None:
        self.scenarios, self.plants = scenarios, plants
        self.recorded = _Rows()
        self.y0 = np.zeros(len(scenarios))
        k = len(scenarios)
        self.ends = [End() for _ in range(k)]
        self.flying = np.ones(k, dtype=bool)
        self.rows = np.zeros(k, dtype=np.int64)
        self.errors: list[Exception | None] = [None] * k
        limits = [s.limits for s in scenarios]
        self.phi_lim = np.radians([lim["max_abs_phi_deg"] for lim in limits])
        self.drift_lim = np.array([lim["max_abs_drift_m"] for lim in limits])
        self.h_lim = np.array([lim["max_height_m"] for lim in limits])
        self.n_max = np.array([s.n_steps for s in scenarios])
        self.n_min = int(self.n_max.min())
        self.cut = min(STRAGGLERS, k // 8)
        """The batch stops when this many landings or fewer still fly (they fly again alone: a batch step costs
        about what a step of a few landings alone costs)."""

    def end(self, mask: np.ndarray, rows: int, reason: str, detail: Any = "") -> None:
        """End the flying landings of ``mask`` with ``reason`` (``detail``: a text, or a function of the index)
        and their first ``rows`` rows."""
        for i in np.flatnonzero(mask & self.flying):
            self.ends[i].reason = reason
            self.ends[i].detail = detail(i) if callable(detail) else detail
            self.rows[i] = rows
        self.flying &= ~mask


def fly_lockstep(scenarios: Sequence[Scenario], plants: Sequence[Plant],
                 stall_s: float | None = None) -> list[Trace | Exception | None]:  # fmt: skip
    """Fly ``scenarios`` (one group, :func:`group_key`) in lockstep, landing i on ``plants[i]``; their traces in
    order, the error that stopped a landing before it flew (a parameter the plant cannot take), or None for a
    landing still flying when the batch stopped (:data:`STRAGGLERS`: fly it alone). ``stall_s``: the time limit
    of one landing, which no step of the batch may exceed (:class:`_Watchdog`)."""
    batch = _Batch(scenarios, plants)
    configs = [_config(s) for s in scenarios]
    ctrl = LOCKSTEP_CONTROLLERS[scenarios[0].controller_name](configs)
    params = [s.plant_parameters() for s in scenarios]
    touchdown = _start(batch, params, ctrl)
    rows = np.array([p.values_np for p in plants])
    dt = scenarios[0].step_s
    sensing = SensorBatch([s.sensors for s in scenarios], dt, batch.n_max, [s.seed for s in scenarios],
                          [p["alpha"] for p in params])  # fmt: skip
    wall0 = time.perf_counter()
    m = sensing.measure(0, rows)
    ctrl.reset(0.0, m)
    u1, u2 = ctrl.step(0.0, m)
    batch.recorded.record(rows, m, u1, u2, ctrl.signal_values())
    for i in np.flatnonzero(touchdown & batch.flying):
        batch.ends[i].touchdown = True
    batch.end(touchdown, 1, "time_limit")  # (its reason: touchdown, set when the traces are made)
    _check_commands(batch, u1, u2, 1, 0.0)
    batch.y0 = rows[:, _I_Y].copy()
    watchdog = _Watchdog(stall_s) if stall_s is not None else None
    try:
        _loop(batch, ctrl, sensing, u1, u2, watchdog)
    finally:
        if watchdog is not None:
            watchdog.done = True
    wall_s = (time.perf_counter() - wall0) / len(scenarios)
    out: list[Trace | Exception | None] = []
    for i, rows_of in enumerate(batch.recorded.landings(batch.rows)):
        if batch.flying[i]:
            with contextlib.suppress(FMIStepError):
                plants[i].terminate()
            out.append(None)
            continue
        end = batch.ends[i]
        end.wall_s = wall_s
        if end.touchdown and end.reason == "time_limit":
            end.reason = "touchdown"
        error = batch.errors[i]
        view = _LandingController(ctrl.signal_names, configs[i])
        out.append(error or finish_landing(scenarios[i], plants[i], view, params[i], rows_of, end))
    return out


class _Watchdog:
    """Ends this worker (``abort()``: it crashed, for the engine) when no step of the batch has finished within one
    landing's time limit. A hung plant instance holds the whole batch (its native call cannot be interrupted);
    the engine flies the landings of a batch whose worker died again one at a time, each with its own limit, so
    the hung one times out alone after one limit instead of after the batch's K."""

    def __init__(self, limit_s: float) -> None:
        self.limit_s = limit_s
        self.last_s = time.monotonic()
        self.done = False
        threading.Thread(target=self._watch, name="slopeland-batch-watchdog", daemon=True).start()

    def _watch(self) -> None:
        while not self.done:
            time.sleep(min(0.5, self.limit_s / 4))
            if not self.done and time.monotonic() - self.last_s > self.limit_s:
                mark_phase("a batch", f"stalled: no step within the {self.limit_s:g} s limit of one landing")
                os.abort()


class _LandingController:
    """Landing i's controller as the trace sees it: the batch's signal names, the landing's own settings."""

    event_names: tuple[str, ...] = ()

    def __init__(self, signal_names: tuple[str, ...], config: CommonConfig) -> None:
        self.signal_names = signal_names
        self.config = config


def _start(batch: _Batch, params: Sequence[dict[str, float]], ctrl: LockstepController) -> np.ndarray:
    """Initialise each landing's plant with the controller's initial command and read its first row (the
    touchdown flags of those rows); a landing whose plant cannot take its parameters does not fly (its error),
    one whose FMU refuses them ends as ``fmi_error``, as a landing flown alone does."""
    u1, u2 = ctrl.initial_command()
    plants = batch.plants
    touchdown = np.zeros(len(plants), dtype=bool)
    for i, (scenario, plant) in enumerate(zip(batch.scenarios, plants, strict=True)):
        only = np.arange(len(plants)) == i
        try:
            check_parameters_reachable(scenario, plant.binding)
            plant.begin(params[i], 0.0)
            plant.set_inputs(float(u1[i]), float(u2[i]))
            plant.end_initialization()
            touchdown[i] = plant.read(0.0)
        except FMIStepError as exc:
            batch.end(only, 0, "fmi_error", str(exc))
        except SlopelandError as exc:  # a parameter the plant lacks, or an FMU that cannot be instantiated
            batch.errors[i] = exc
            batch.flying[i] = False
    return touchdown


def _check_commands(batch: _Batch, u1: np.ndarray, u2: np.ndarray, rows: int, t_s: float) -> None:
    """End the flying landings whose commands are not finite (the controller's failure) with their ``rows``."""
    if np.isfinite(u1 + u2).all():  # (a finite sum: both finite)
        return
    bad = ~(np.isfinite(u1) & np.isfinite(u2))
    batch.end(bad, rows, "non_finite", lambda i: f"controller returned u1 = {float(u1[i])}, u2 = {float(u2[i])} at "
                                                 f"t = {t_s:g} s")  # fmt: skip


def _loop(batch: _Batch, ctrl: LockstepController, sensing: SensorBatch, u1: np.ndarray, u2: np.ndarray,
          watchdog: _Watchdog | None) -> None:  # fmt: skip
    """The master loop over the batch: set -> doStep -> read -> envelope -> measure -> control, until every
    landing has ended (the landings that ended ride along in the arrays, their rows no longer recorded)."""
    plants, recorded, y0, dt = batch.plants, batch.recorded, batch.y0, batch.scenarios[0].step_s
    stepper = BatchStep([p.instance for p in plants])
    signals = ctrl.signal_values()
    k = 0
    with np.errstate(all="ignore"):  # the landings that ended compute on their last rows, unused
        while batch.flying.sum() > batch.cut:
            stepper.active[:] = batch.flying
            stepper.inputs[:, 0], stepper.inputs[:, 1] = u1, u2
            if stepper.step(k * dt, dt):
                batch.end(stepper.active == 0, k + 1, "fmi_error", lambda i: str(stepper.error(i)))
            k += 1
            t = k * dt
            if watchdog is not None:
                watchdog.last_s = time.monotonic()
            rows, flying = stepper.reals, batch.flying
            touchdown = flying & (stepper.bools[:, 0] != 0)
            if touchdown.any():
                for i in np.flatnonzero(touchdown):
                    plants[i].contact_row(rows[i])
                    batch.ends[i].touchdown = True
            m = sensing.measure(k, rows)
            phi, h, drift = rows[:, _I_PHI], rows[:, _I_H], rows[:, _I_Y] - y0
            out = flying & ~((np.abs(phi) <= batch.phi_lim) & (np.abs(drift) <= batch.drift_lim) & (h <= batch.h_lim))
            new1, new2 = ctrl.step(t, m)
            new_signals = ctrl.signal_values()
            if out.any():  # a landing leaving the envelope records its row with the last commands, no new step
                kept = tuple(np.where(out, a, b) for a, b in zip((u1, u2, *signals), (new1, new2, *new_signals),
                                                                  strict=True))  # fmt: skip
                recorded.record(rows, m, kept[0], kept[1], kept[2:])
                for i in np.flatnonzero(out):
                    reason, detail = envelope_reason(float(phi[i]), float(h[i]), float(drift[i]),
                                                     batch.scenarios[i].limits)  # fmt: skip
                    batch.end(np.arange(len(out)) == i, k + 1, reason, detail)
            else:
                recorded.record(rows, m, new1, new2, new_signals)
            batch.end(touchdown, k + 1, "time_limit")  # (touchdown: set when the traces are made)
            _check_commands(batch, new1, new2, k + 1, t)
            if k >= batch.n_min:
                batch.end(batch.n_max <= k, k + 1, "time_limit")
            u1, u2, signals = new1, new2, new_signals
