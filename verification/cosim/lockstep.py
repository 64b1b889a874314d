"""Fly landings in lockstep in K slots (issue 22's batched path, docs/batching.md): the runner's loop over arrays.

The same master loop as :func:`~slopeland.verification.cosim.runner.run_scenario` flies for one landing: read ->
envelope -> measure -> control -> set -> doStep until a stop. Here each stage is one call for all K slots: the
plant through :class:`~.batch_step.BatchStep` (one native call per step), the sensor layer through
:class:`~.sensor_batch.SensorBatch`, the controller through :mod:`slopeland.controller.lockstep`. Each landing
ends on its own (touchdown, time limit, envelope, non-finite values, an FMI error of its instance); its trace is
assembled then, as a landing flown alone is (``finish_landing``), and the next waiting landing takes its slot
(the slot's plant instance reset, its sensor tables and controller state those of the new landing, which counts
its own steps and time from 0), so the batch stays full until none waits.

A batch is one group (:func:`group_key`): the same step size and controller, settings that differ only in
numbers, the same plant, which must be :attr:`~.plant.Plant.batchable` (for other plants and for users' own
controllers the landings fly one at a time). Each slot has its own FMU instance (``get_plants``). The wall time a
landing records is its share of the batch's (the loop's wall time over the landings flown).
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
from ...controller.lockstep_flow import LockstepIndiFlow
from ...controller.lockstep_soft import LockstepIndiSoft
from ..executors import mark_phase
from .batch_step import BatchStep
from .mapfile import DISTURBANCE_INPUTS
from .mapping import REAL_OUTPUTS, ROW_INDEX
from .plant import Plant
from .runner import End, check_plant_reaches, envelope_reason, finish_landing
from .scenario import Scenario
from .sensor_batch import SensorBatch
from .trace import MEASUREMENT_COLUMNS, Trace

__all__ = ["LOCKSTEP_CONTROLLERS", "fly_lockstep", "group_key"]

LOCKSTEP_CONTROLLERS: dict[str, type[LockstepController]] = {
    "indi": LockstepIndi,
    "pid": LockstepPid,
    "indi-soft": LockstepIndiSoft,
    "indi-flow": LockstepIndiFlow,
}
"""The built-in controllers, which fly in batches (users' own fly one landing at a time)."""
STRAGGLERS = 4
"""A batch of K slots stops when no landing waits and this many (times K // 64 from K = 64 on; at most K // 8) or
fewer still fly; those are flown again alone from the start."""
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
    """Each slot's rows for the landing it holds, as they are produced: a block of :data:`CHUNK` steps over the
    slots, moved into each landing's own pieces when it is full; a landing that ends takes its rows from both."""

    CHUNK = 64

    def __init__(self, slots: int, signals: int) -> None:
        self.plant = np.zeros((self.CHUNK, slots, len(REAL_OUTPUTS)))
        self.io = np.zeros((self.CHUNK, len(_MEASURED) + 2, slots))
        self.signals = np.zeros((self.CHUNK, signals, slots))
        self.w = 0
        """The block's next row."""
        self.first = np.zeros(slots, dtype=np.int64)
        """Where the slot's landing starts in the block (0: before it)."""
        self.pieces: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = [[] for _ in range(slots)]

    def start(self, slot: int) -> None:
        """The slot's next row is the first of a new landing."""
        self.pieces[slot] = []
        self.first[slot] = self.w

    def record(self, rows: np.ndarray, m: Any, u1: np.ndarray, u2: np.ndarray, signals: tuple,
               holding: np.ndarray) -> None:  # fmt: skip
        """Row k of every slot: the plant outputs read at t_k, what the controller got and what it returned
        (``holding``: the slots holding a landing, whose rows a full block moves into their pieces)."""
        w = self.w
        self.plant[w] = rows
        self.io[w] = (*(getattr(m, name) for name in _MEASURED), u1, u2)
        self.signals[w] = signals
        self.w = w + 1
        if self.w == self.CHUNK:
            for slot in np.flatnonzero(holding):
                self.pieces[slot].append(self._part(slot))
            self.w = 0
            self.first[:] = 0

    def _part(self, slot: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, b = self.first[slot], self.w
        return self.plant[a:b, slot].copy(), self.io[a:b, :, slot].copy(), self.signals[a:b, :, slot].copy()

    def landing(self, slot: int, n: int) -> _LandingRows:
        """The first ``n`` rows of the slot's landing."""
        if n == 0:
            return _LandingRows(None, 0)
        pieces = [*self.pieces[slot], self._part(slot)]
        return _LandingRows(tuple(np.concatenate([piece[j] for piece in pieces])[:n] for j in range(3)), n)


class _LandingRows:
    """A landing's ``n`` rows (plant outputs, measurements and commands, signals: one array each, a row per
    step), with the column methods of :class:`~.runner.RowRecorder`."""

    def __init__(self, blocks: tuple[np.ndarray, np.ndarray, np.ndarray] | None, n: int) -> None:
        self._blocks, self._n = blocks, n

    def __len__(self) -> int:
        return self._n

    def _column(self, which: int, j: int) -> np.ndarray:
        return np.empty(0) if self._blocks is None else self._blocks[which][:, j].copy()

    def plant_columns(self) -> dict[str, np.ndarray]:
        return {name: self._column(0, j) for j, name in enumerate(REAL_OUTPUTS)}

    def io_columns(self) -> dict[str, np.ndarray]:
        cols = {c.name: self._column(1, j) for j, c in enumerate(MEASUREMENT_COLUMNS)}
        cols["u1"], cols["u2"] = self._column(1, len(_MEASURED)), self._column(1, len(_MEASURED) + 1)
        return cols

    def signal_columns(self, signal_names: tuple[str, ...]) -> dict[str, np.ndarray]:
        return {name: self._column(2, j) for j, name in enumerate(signal_names)}


class _Batch:
    """A batch in flight: which landing each slot holds and its step, how each landing ended, their traces."""

    def __init__(self, scenarios: Sequence[Scenario], plants: Sequence[Plant], ctrl: LockstepController,
                 sensing: SensorBatch, configs: Sequence[CommonConfig],
                 params: Sequence[dict[str, float]]) -> None:  # fmt: skip
        self.scenarios, self.plants, self.ctrl, self.sensing, self.configs = scenarios, plants, ctrl, sensing, configs
        n, s = len(scenarios), len(plants)
        self.params = params
        self.ends = [End() for _ in range(n)]
        self.out: list[Trace | Exception | None] = [None] * n
        self.queued = 0
        """The next landing to put in a slot."""
        self.holds = np.full(s, -1)
        """The landing each slot holds (-1: none)."""
        self.sensed = list(range(s))  # the landing the sensor layer and the controller hold in each slot
        self.k = np.zeros(s, dtype=np.int64)
        """Each slot's step: the row its landing reads next, counted from its start."""
        self.flying = np.zeros(s, dtype=bool)
        self.starting = np.zeros(s, dtype=bool)
        """Slots whose landing measures its first row this step (read at initialisation: not stepped)."""
        self.first_rows = np.zeros((s, len(REAL_OUTPUTS)))
        self.first_touchdown = np.zeros(s, dtype=bool)
        self.ended = np.zeros(s, dtype=bool)
        """Slots whose landing ended this step (its trace made, the slot refilled, once the step is recorded)."""
        self.rows = np.zeros(s, dtype=np.int64)
        """The rows of each slot's landing once it ended."""
        self.u1, self.u2 = np.zeros(s), np.zeros(s)
        self.y0, self.phi_lim, self.drift_lim, self.h_lim = np.zeros(s), np.zeros(s), np.zeros(s), np.zeros(s)
        self.n_max = np.zeros(s, dtype=np.int64)
        self.cut = min(STRAGGLERS * max(1, s // 64), s // 8)
        """The batch stops when no landing waits and this many or fewer still fly (they fly again alone: a step
        of a batch of K slots costs about what a step of K / 16 landings alone costs)."""
        self.recorded = _Rows(s, len(ctrl.signal_names))
        self.stepper: BatchStep | None = None
        self.disturbances: list[np.ndarray | None] = [None] * s
        """Each slot's landing's disturbance inputs per step, in the plant's input order after u1 and u2
        (:meth:`.scenario.Scenario.disturbance_table`; None: it sets none)."""
        self.disturbed = np.zeros(s, dtype=bool)
        """Slots whose landing sets disturbance inputs."""
        self._disturbance_columns = [DISTURBANCE_INPUTS.index(n) for n in plants[0].binding.disturbances]
        a, b = plants[0].batch_inputs()
        self.to_fmu = None if (a == 1.0).all() and (b == 0.0).all() else (a, b)
        """(a, b) per FMU input, ``fmu = a * contract + b``: None for a plant taking contract units."""
        self.alpha, self.b_c = np.zeros(s), np.zeros(s)
        """Each slot's landing's slope and camera offset as its plant flies them (its camera geometry)."""

    def end(self, mask: np.ndarray, rows: np.ndarray | int, reason: str, detail: Any = "") -> None:
        """End the landings flying in the slots of ``mask`` with ``reason`` (``detail``: a text, or a function of
        the slot) and their first ``rows`` rows (an array over the slots, or one count)."""
        for i in np.flatnonzero(mask & self.flying):
            end = self.ends[self.holds[i]]
            end.reason = reason
            end.detail = detail(i) if callable(detail) else detail
            self.rows[i] = rows[i] if isinstance(rows, np.ndarray) else rows
            self.ended[i] = True
        self.flying &= ~mask

    def fill(self, slot: int) -> None:
        """Put the next waiting landing in ``slot`` (initialised with the controller's initial command, its first
        row read); a landing whose plant cannot take its parameters does not fly (its error), one whose FMU
        refuses them ends as ``fmi_error`` with no rows, as a landing flown alone does; no landing left: empty."""
        while self.queued < len(self.scenarios):
            j = self.queued
            self.queued += 1
            if self._start(slot, j):
                return
        self.holds[slot] = -1

    def _start(self, slot: int, j: int) -> bool:
        scenario, plant, params = self.scenarios[j], self.plants[slot], self.params[j]
        if self.sensed[slot] != j:
            self.sensing.load(slot, j)
            self.ctrl.load(slot, self.configs[j])
            self.sensed[slot] = j
        u1, u2 = (float(u[slot]) for u in self.ctrl.initial_command())
        self.holds[slot], self.k[slot] = j, 0
        table = scenario.disturbance_table
        self.disturbances[slot] = None if table is None else self._fmu_disturbances(table)
        self.disturbed[slot] = table is not None
        if self.stepper is not None:
            self.stepper.inputs[slot, 2:] = 0.0  # (the slot's last landing may have set some)
        try:
            check_plant_reaches(scenario, plant.binding)
            plant.begin(params, 0.0)
            if table is not None:
                plant.set_disturbances(table[0])
            plant.set_inputs(u1, u2)
            plant.end_initialization()
            self.first_touchdown[slot] = plant.read(0.0)
        except FMIStepError as exc:
            self.ends[j].reason, self.ends[j].detail = "fmi_error", str(exc)
            self.out[j] = self._finish(slot, j, _LandingRows(None, 0))
            return False
        except SlopelandError as exc:  # a parameter the plant lacks, or an FMU that cannot be instantiated
            self.out[j] = exc
            return False
        if self.stepper is not None and plant.instance is not self.stepper.instances[slot]:
            self.stepper.replace(slot, plant.instance)  # (a plant starts a new instance after a failed run)
        lim = scenario.limits
        self.alpha[slot], self.b_c[slot] = plant.alpha, plant.b_c
        self.first_rows[slot] = plant.values_np
        self.y0[slot] = self.first_rows[slot, _I_Y]
        self.phi_lim[slot] = np.radians(lim["max_abs_phi_deg"])
        self.drift_lim[slot], self.h_lim[slot] = lim["max_abs_drift_m"], lim["max_height_m"]
        self.n_max[slot] = scenario.n_steps
        self.flying[slot] = self.starting[slot] = True
        self.recorded.start(slot)
        return True

    def _fmu_disturbances(self, table: np.ndarray) -> np.ndarray:
        """A landing's disturbance inputs per step (contract units, :data:`~.mapfile.DISTURBANCE_INPUTS` order)
        as the plant's bound inputs in its units."""
        bound = table[:, self._disturbance_columns]
        return bound if self.to_fmu is None else bound * self.to_fmu[0][2:] + self.to_fmu[1][2:]

    def set_commands(self, u1: np.ndarray, u2: np.ndarray) -> None:
        """The commands (contract units) of every slot for its next step, in the plant's units."""
        inputs = self.stepper.inputs
        if self.to_fmu is None:
            inputs[:, 0], inputs[:, 1] = u1, u2
        else:
            (a1, a2), (b1, b2) = self.to_fmu[0][:2], self.to_fmu[1][:2]
            inputs[:, 0], inputs[:, 1] = u1 * a1 + b1, u2 * a2 + b2

    def _finish(self, slot: int, j: int, rows: _LandingRows) -> Trace:
        end = self.ends[j]
        if end.touchdown and end.reason == "time_limit":
            end.reason = "touchdown"
        view = _LandingController(self.ctrl.signal_names, self.ctrl.event_names, self.configs[j])
        return finish_landing(self.scenarios[j], self.plants[slot], view, self.params[j], rows, end)

    def close_ended(self) -> None:
        """Make the traces of the landings that ended this step and put the next waiting landings in their slots."""
        if not self.ended.any():
            return
        for slot in np.flatnonzero(self.ended):
            j = int(self.holds[slot])
            self.out[j] = self._finish(slot, j, self.recorded.landing(slot, int(self.rows[slot])))
            self.fill(slot)
        self.ended[:] = False


def fly_lockstep(scenarios: Sequence[Scenario], plants: Sequence[Plant],
                 stall_s: float | None = None) -> list[Trace | Exception | None]:  # fmt: skip
    """Fly ``scenarios`` (one group, :func:`group_key`) in lockstep in ``len(plants)`` slots, one plant each:
    when a landing ends, the next one takes its slot, so the batch stays full until none waits. Their traces in
    order, the error that stopped a landing before it flew (a parameter the plant cannot take), or None for a
    landing still flying when the batch stopped (:data:`STRAGGLERS`: fly it alone). ``stall_s``: the time limit
    of one landing, which no step of the batch may exceed (:class:`_Watchdog`)."""
    slots = min(len(plants), len(scenarios))
    plants = plants[:slots]
    configs = [_config(s) for s in scenarios]
    params = [s.plant_parameters() for s in scenarios]
    ctrl = LOCKSTEP_CONTROLLERS[scenarios[0].controller_name](configs[:slots])
    sensing = SensorBatch([s.sensors for s in scenarios], scenarios[0].step_s, [s.n_steps for s in scenarios],
                          [s.seed for s in scenarios], [p["alpha"] for p in params], slots,
                          schedules=[s.sensor_schedules() for s in scenarios])  # fmt: skip
    batch = _Batch(scenarios, plants, ctrl, sensing, configs, params)
    for slot in range(slots):
        batch.fill(slot)
    batch.stepper = BatchStep([p.instance for p in plants])
    wall0 = time.perf_counter()
    watchdog = _Watchdog(stall_s) if stall_s is not None else None
    try:
        _loop(batch, watchdog)
    finally:
        if watchdog is not None:
            watchdog.done = True
    wall_s = (time.perf_counter() - wall0) / len(scenarios)
    for slot in np.flatnonzero(batch.flying):  # stopped with a few still flying: they fly again alone
        with contextlib.suppress(FMIStepError):
            plants[slot].terminate()
    for trace in batch.out:  # (made as each landing ended: its share of the loop's time is known only now)
        if isinstance(trace, Trace):
            trace.metrics["wall_s"] = wall_s
    return batch.out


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
    """Landing i's controller as the trace sees it: the batch's signal and event names, the landing's own
    settings."""

    def __init__(self, signal_names: tuple[str, ...], event_names: tuple[str, ...], config: CommonConfig) -> None:
        self.signal_names, self.event_names = signal_names, event_names
        self.config = config


def _check_commands(batch: _Batch, u1: np.ndarray, u2: np.ndarray, t_s: np.ndarray) -> None:
    """End the flying landings whose commands are not finite (the controller's failure) with this step's row."""
    if np.isfinite(u1 + u2).all():  # (a finite sum: both finite)
        return
    bad = ~(np.isfinite(u1) & np.isfinite(u2))
    batch.end(bad, batch.k + 1, "non_finite", lambda i: f"controller returned u1 = {float(u1[i])}, u2 = "
                                                         f"{float(u2[i])} at t = {float(t_s[i]):g} s")  # fmt: skip


def _set_disturbances(batch: _Batch, stepping: np.ndarray) -> None:
    """The disturbance inputs of the stepping slots for their next step (zero for landings that set none)."""
    if not batch.disturbed.any():
        return
    inputs, tables = batch.stepper.inputs, batch.disturbances
    for i in np.flatnonzero(batch.disturbed & stepping):
        inputs[i, 2:] = tables[i][batch.k[i]]


def _loop(batch: _Batch, watchdog: _Watchdog | None) -> None:
    """The master loop over the slots: set -> doStep -> read -> envelope -> measure -> control, each landing at
    its own step, until no landing waits and at most :attr:`_Batch.cut` fly (the slots without a flying landing
    ride along in the arrays, their rows not recorded)."""
    plants, recorded, ctrl, sensing = batch.plants, batch.recorded, batch.ctrl, batch.sensing
    plant = plants[0]  # (every slot's plant has the one binding: its conversions are the batch's)
    stepper, dt = batch.stepper, batch.scenarios[0].step_s
    zeros = np.zeros(len(plants))
    signals = ctrl.signal_values()
    u1, u2 = batch.u1, batch.u2
    with np.errstate(all="ignore"):  # the slots without a landing compute on their last rows, unused
        while batch.flying.any() and (batch.queued < len(batch.scenarios) or batch.flying.sum() > batch.cut):
            starting = batch.starting.copy()
            stepping = batch.flying & ~starting
            stepper.active[:] = stepping
            batch.set_commands(u1, u2)
            _set_disturbances(batch, stepping)
            stepper.times_s[:] = batch.k * dt
            if stepping.any() and stepper.step(dt):
                batch.end(stepping & (stepper.active == 0), batch.k + 1, "fmi_error", lambda i: str(stepper.error(i)))
            batch.k += stepping
            t = batch.k * dt
            if watchdog is not None:
                watchdog.last_s = time.monotonic()
            flying = batch.flying
            stepped = plant.batch_rows(stepper.reals, (u1, u2), batch.alpha, batch.b_c)
            rows = np.where(starting[:, None], batch.first_rows, stepped) if starting.any() else stepped
            contact = plant.batch_contact(stepper.reals, stepper.bools)
            touchdown = flying & np.where(starting, batch.first_touchdown, contact)
            if touchdown.any():
                for i in np.flatnonzero(touchdown & ~starting):
                    plants[i].contact_row(rows[i])
                for i in np.flatnonzero(touchdown):
                    batch.ends[batch.holds[i]].touchdown = True
            m = sensing.measure(batch.k.copy(), rows)
            if starting.any():
                ctrl.reset_where(starting, zeros, m)
                batch.starting &= ~starting
            phi, h, drift = rows[:, _I_PHI], rows[:, _I_H], rows[:, _I_Y] - batch.y0
            inside = (np.abs(phi) <= batch.phi_lim) & (np.abs(drift) <= batch.drift_lim) & (h <= batch.h_lim)
            out = flying & ~starting & ~inside
            new1, new2 = ctrl.step(t, m)
            new_signals = ctrl.signal_values()
            holding = batch.holds >= 0
            if out.any():  # a landing leaving the envelope records its row with the last commands, no new step
                kept = tuple(np.where(out, a, b) for a, b in zip((u1, u2, *signals), (new1, new2, *new_signals),
                                                                  strict=True))  # fmt: skip
                recorded.record(rows, m, kept[0], kept[1], kept[2:], holding)
                for i in np.flatnonzero(out):
                    reason, detail = envelope_reason(float(phi[i]), float(h[i]), float(drift[i]),
                                                     batch.scenarios[batch.holds[i]].limits)  # fmt: skip
                    batch.end(np.arange(len(out)) == i, batch.k + 1, reason, detail)
            else:
                recorded.record(rows, m, new1, new2, new_signals, holding)
            batch.end(touchdown, batch.k + 1, "time_limit")  # (touchdown: set when the trace is made)
            _check_commands(batch, new1, new2, t)
            batch.end(batch.k >= batch.n_max, batch.k + 1, "time_limit")
            u1, u2, signals = new1, new2, new_signals
            batch.close_ended()
