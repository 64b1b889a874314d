"""Time-varying scenario inputs through control points: the plant's disturbance inputs and two sensor settings.

A scenario's ``[inputs]`` table holds one table per signal, named after the contract input it drives (the
README's scenario format, docs/plant.md)::

    [inputs.F_dist_Y]            # disturbance force along the world Y axis [N]
    times_s = [0.0, 4.0, 6.0]    # control-point times, strictly increasing, >= 0
    values = [0.0, 0.12, -0.12]  # the signal at those times, in the input's contract unit (N, N, N.m)
    interpolation = "linear"     # "linear" (default) or "constant" (each value held until the next time)

``[inputs.camera_delay_s]`` (s, 0-10) and ``[inputs.dropout_prob]`` (0 <= p < 1) vary those sensor settings over
time instead of ``[sensors]`` (a scenario sets each in one place): the frame taken at step k is delayed by the
signal at t_k and lost with the probability at t_k (the same random draws as a constant ``dropout_prob``).

Before the first control point a signal holds its first value, after the last its last. The plant's inputs are
set at each communication point and held over the step (FMI co-simulation inputs without input derivatives):
the value flown over ``[t_k, t_k + step_s)`` is the signal at ``t_k`` (:func:`sample`). A scenario without
``[inputs]`` sets no disturbance: the inputs stay at their default 0.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...fmus.variables import BY_NAME
from ..validation import Fields, is_number
from .mapfile import DISTURBANCE_INPUTS

__all__ = ["DISTURBANCES", "INTERPOLATIONS", "MAX_POINTS", "SENSOR_SIGNALS", "SIGNALS", "InputSignal",
           "disturbance_table", "sensor_schedules", "validate_inputs"]  # fmt: skip

DISTURBANCES: dict[str, str] = {name: BY_NAME[name].unit for name in DISTURBANCE_INPUTS}
"""The disturbance inputs of the plant contract a scenario may drive, with their units (contract order)."""
SENSOR_SIGNALS: dict[str, tuple[str, float, float]] = {"camera_delay_s": ("s", 0.0, 10.0),
                                                       "dropout_prob": ("1", 0.0, 1.0)}  # fmt: skip
"""Sensor settings a scenario may vary over time instead of setting ``[sensors]``: unit and the range of values
([low, high), high excluded for ``dropout_prob``, included for the delay)."""
SIGNALS = (*DISTURBANCES, *SENSOR_SIGNALS)
"""Every signal name of ``[inputs]``."""
INTERPOLATIONS = ("linear", "constant")
MAX_POINTS = 1024
"""Most control points of one signal."""
_KEYS = ("times_s", "values", "interpolation")


@dataclass(frozen=True)
class InputSignal:
    """One input through control points: ``values`` (contract unit) at ``times_s``, linear or held between."""

    name: str
    times_s: tuple[float, ...]
    values: tuple[float, ...]
    interpolation: str = "linear"

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        """The signal at the times ``t_s`` (the first value before the first point, the last after the last)."""
        times, values = np.asarray(self.times_s), np.asarray(self.values)
        if self.interpolation == "linear":
            return np.interp(t_s, times, values)
        index = np.searchsorted(times, t_s, side="right") - 1
        return values[np.clip(index, 0, len(values) - 1)]

    @property
    def nonzero(self) -> bool:
        """True when the signal is not zero everywhere."""
        return any(v != 0.0 for v in self.values)


def validate_inputs(fields: Fields, table: Mapping[str, Any]) -> dict[str, InputSignal]:
    """The ``[inputs]`` table: at most one signal per input of :data:`SIGNALS`, each checked (one line naming
    the key)."""
    fields.unknown(table, SIGNALS, sort_allowed=False)
    signals = {name: _signal(fields.sub(f"{name}."), name, fields.table(name, table[name]))
               for name in SIGNALS if name in table}  # fmt: skip
    for name, (_, low, high) in SENSOR_SIGNALS.items():
        for i, value in enumerate(signals[name].values if name in signals else ()):
            if not low <= value <= high or (name == "dropout_prob" and value == high):
                closing = ")" if name == "dropout_prob" else "]"
                raise fields.sub(f"{name}.").fail(f"values[{i}]", f"must be in [{low:g}, {high:g}{closing} "
                                                                  f"(got {value!r})")  # fmt: skip
    return signals


def _signal(fields: Fields, name: str, table: Mapping[str, Any]) -> InputSignal:
    fields.unknown(table, _KEYS, sort_allowed=False)
    for key in ("times_s", "values"):
        if key not in table:
            raise fields.fail(key, "required (a list of numbers)")
    times = _numbers(fields, "times_s", table["times_s"])
    values = _numbers(fields, "values", table["values"])
    if len(values) != len(times):
        raise fields.fail("values", f"needs one value per time in times_s ({len(times)}), got {len(values)}")
    if times[0] < 0.0:
        raise fields.fail("times_s", f"must be >= 0 (got {times[0]!r})")
    for a, b in itertools.pairwise(times):
        if not b > a:
            raise fields.fail("times_s", f"must be strictly increasing (got {a!r} then {b!r})")
    interpolation = fields.choice("interpolation", table.get("interpolation", "linear"), INTERPOLATIONS)
    return InputSignal(name, times, values, interpolation)


def _numbers(fields: Fields, key: str, value: Any) -> tuple[float, ...]:
    if not isinstance(value, list) or not value:
        raise fields.fail(key, "must be a non-empty list of numbers")
    if len(value) > MAX_POINTS:
        raise fields.fail(key, f"at most {MAX_POINTS} control points (got {len(value)})")
    for i, v in enumerate(value):
        if not is_number(v) or not math.isfinite(v):
            raise fields.fail(f"{key}[{i}]", f"must be a finite number (got {v!r})")
    return tuple(float(v) for v in value)


def sensor_schedules(signals: Mapping[str, InputSignal], step_s: float, n_steps: int) -> dict[str, np.ndarray]:
    """The time-varying sensor settings at each control step (:data:`SENSOR_SIGNALS` present), ``n_steps + 1``
    values each: step k's camera delay, and the loss probability of a frame taken at step k."""
    names = [name for name in SENSOR_SIGNALS if name in signals]
    if not names:
        return {}
    t_s = np.arange(n_steps + 1) * step_s
    return {name: signals[name].sample(t_s) for name in names}


def disturbance_table(signals: Mapping[str, InputSignal], step_s: float, n_steps: int) -> np.ndarray | None:
    """The disturbance inputs flown over each step, ``(n_steps + 1, 3)`` in :data:`DISTURBANCES` order (row k:
    the signals at ``t_k = k step_s``, held over ``[t_k, t_k + step_s)``); None when every signal is zero."""
    if not any(signals[name].nonzero for name in DISTURBANCES if name in signals):
        return None
    t_s = np.arange(n_steps + 1) * step_s
    table = np.zeros((n_steps + 1, len(DISTURBANCES)))
    for j, name in enumerate(DISTURBANCES):
        if name in signals:
            table[:, j] = signals[name].sample(t_s)
    return table
