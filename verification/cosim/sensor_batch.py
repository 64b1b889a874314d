"""The sensor layer over K landings flown in lockstep (issue 22's batched path): one array operation per channel
and step for all K, each landing with its own settings, seed, step count and slope.

It computes what :class:`~slopeland.verification.cosim.sensors.SensorLayer` computes for one landing (the module
docstring there lists the settings), in the same order of floating-point operations, so that landing i of a
batch measures bit for bit what it measures alone (tests/test_sensors.py flies both). Each landing's noise is
drawn up front from its own ``numpy.random.default_rng(seed)`` in the one-landing layer's channel order; a landing
whose settings change nothing (the paper's ideal sensing) draws nothing and measures plant truth, as
:class:`~slopeland.verification.cosim.sensors.IdealSensing` does. A landing's time-varying camera delay and
frame-loss probability (``[inputs.camera_delay_s]``, ``[inputs.dropout_prob]``) are followed step by step as the
one-landing layer follows them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .mapping import ROW_INDEX
from .sensors import (
    NUMERIC_DEFAULTS,
    height_factor,
    height_noise,
    is_ideal,
    plain_height,
    sample_index,
    slope_measured_rad,
)

__all__ = ["MeasurementBatch", "SensorBatch"]

_DIV_L, _DIV_R, _VENTRAL = ROW_INDEX["div_L"], ROW_INDEX["div_R"], ROW_INDEX["ventral_flow"]
_PHI, _OMEGA, _H = ROW_INDEX["phi"], ROW_INDEX["omega"], ROW_INDEX["h"]
_CAMERA = slice(_DIV_L, _VENTRAL + 1)  # (div_L, div_R, ventral_flow): adjacent in the contract row
_IMU = (_PHI, _OMEGA)
assert (_DIV_R, _VENTRAL) == (_DIV_L + 1, _DIV_L + 2)


class MeasurementBatch:
    """What the K vehicles measure at one control instant: the fields of
    :class:`~slopeland.controller.base.Measurements` as arrays over the landings (float64, ``new_frame`` bool)."""

    __slots__ = ("alpha", "div_L", "div_R", "frame_time_s", "h", "new_frame", "omega", "phi", "ventral_flow")

    def __init__(self, k: int) -> None:
        for name in self.__slots__:
            setattr(self, name, np.zeros(k, dtype=bool if name == "new_frame" else np.float64))


class _DelayLines:
    """Pure delays of sampled signals, one line per (slot, channel): lag ``delay_s / step_s`` samples, the
    fractional part by linear interpolation, the first sample held before the delay has passed. Each slot's lines
    take the delays of the landing :meth:`load` puts there and count its own steps; a batch whose landings have
    no delay at all keeps no history."""

    def __init__(self, delays_s: np.ndarray, step_s: float, n: int, slots: int) -> None:
        lag = delays_s / step_s  # (landings, channels): every landing that may fly in a slot (its largest delay)
        self.step_s, self.channels = step_s, delays_s.shape[1]
        self.varying: dict[int, tuple[slice, np.ndarray, np.ndarray]] = {}
        """Slot -> (its lines, lag and fraction per step) for a delay that varies over time."""
        self.any = bool(lag.any())
        self.lag_max = int(np.floor(lag).max()) if lag.size else 0
        self.all_exact = bool((lag == np.floor(lag)).all())
        self.width = slots * self.channels
        self.lines = np.arange(self.width)
        self.lag = np.zeros(self.width, dtype=np.int64)
        self.frac = np.zeros(self.width)
        self.exact = np.ones(self.width, dtype=bool)
        self.history = np.zeros((n + 1) * self.width if self.any else 0)

    def load(self, slot: int, delays_s: np.ndarray, schedule_s: np.ndarray | None = None) -> None:
        """Slot ``slot``'s lines take these delays (one per channel) from its next step 0 on; ``schedule_s``: a
        delay per step instead, the same on every channel (a time-varying camera delay)."""
        lines = slice(slot * self.channels, (slot + 1) * self.channels)
        self.varying.pop(slot, None)
        if schedule_s is not None:
            lag = schedule_s / self.step_s
            self.varying[slot] = (lines, np.floor(lag).astype(np.int64), lag - np.floor(lag))
            self.all_exact = False
            delays_s = np.full(self.channels, schedule_s[0])
        lag = delays_s / self.step_s
        self.lag[lines] = np.floor(lag)
        self.frac[lines] = lag - np.floor(lag)
        self.exact[lines] = self.frac[lines] == 0.0

    def _follow_schedules(self, k: int | np.ndarray) -> None:
        """The lags of the slots whose delay varies, at each slot's step ``k``."""
        for slot, (lines, lags, fracs) in self.varying.items():
            step = int(k[slot]) if isinstance(k, np.ndarray) else k
            step = min(step, len(lags) - 1)
            self.lag[lines], self.frac[lines] = lags[step], fracs[step]
            self.exact[lines] = fracs[step] == 0.0

    def push(self, k: int | np.ndarray, values: np.ndarray) -> np.ndarray:
        """Store the samples (slots, channels) of step k (one step for every slot, or each slot's own); the
        delayed samples of that step."""
        if not self.any:
            return values
        if self.varying:
            self._follow_schedules(k)
        h, w = self.history, self.width
        if isinstance(k, np.ndarray):
            k_line = np.repeat(k, self.channels)
            h[k_line * w + self.lines] = values.ravel()
            passed = int(k.min()) > self.lag_max
        else:
            k_line = k
            h[k * w : (k + 1) * w] = values.ravel()
            passed = k > self.lag_max
        i = k_line - self.lag
        if passed:  # every line has passed its delay: no clipping
            at = h.take(i * w + self.lines)
            if not self.all_exact:
                before = h.take((i - 1) * w + self.lines)
                at = np.where(self.exact, at, at + self.frac * (before - at))
            return at.reshape(values.shape)
        at = h.take(np.maximum(i, 0) * w + self.lines)
        if not self.all_exact:
            before = h.take(np.maximum(i - 1, 0) * w + self.lines)
            at = np.where(self.exact, at, at + self.frac * (before - at))
        return np.where(i <= 0, h[:w], at).reshape(values.shape)


class SensorBatch:
    """Turns the truth of the landings in its slots (contract rows, slots x outputs) into their measurements.

    ``settings``, ``n_steps``, ``seeds`` and ``alpha_rad`` describe every landing that may fly in a slot (a
    batch's queue); slot i holds landing i until :meth:`load` puts another there (``slots``: how many, all the
    landings when None). A slot counts its own landing's steps: :meth:`measure` takes one step for all slots or
    each slot's own.
    """

    def __init__(self, settings: Sequence[Mapping[str, Any]], step_s: float, n_steps: Sequence[int],
                 seeds: Sequence[int], alpha_rad: Sequence[float], slots: int | None = None, *,
                 schedules: Sequence[Mapping[str, np.ndarray]] | None = None) -> None:  # fmt: skip
        """``schedules``: per landing, the sensor settings it varies over time (``camera_delay_s``,
        ``dropout_prob``, a value per step: :meth:`~.scenario.Scenario.sensor_schedules`)."""
        self.settings, self.n_steps, self.seeds, self.alpha_rad = settings, n_steps, seeds, alpha_rad
        self.schedules = schedules or [{} for _ in settings]
        k = len(settings) if slots is None else slots
        n = max(n_steps) + 1
        self.step_s, self._n, self._slots = step_s, n, np.arange(k)
        s = {key: np.array([float(x[key]) for x in settings]) for key in NUMERIC_DEFAULTS}
        self._numeric = s
        largest = np.array([max(float(x["camera_delay_s"]), float(np.max(sch.get("camera_delay_s", 0.0))))
                            for x, sch in zip(settings, self.schedules, strict=True)])  # fmt: skip
        self.camera_delay = _DelayLines(np.repeat(largest[:, None], 3, axis=1), step_s, n - 1, k)
        self.imu_delay = _DelayLines(np.repeat(s["imu_delay_s"][:, None], 2, axis=1), step_s, n - 1, k)
        self.plain_height = all(plain_height(x) for x in settings)
        if not self.plain_height:
            self.height_noise, self.height_fresh = np.zeros((n, k)), np.ones((n, k), dtype=bool)
            self.height_delay = _DelayLines(s["height_delay_s"][:, None], step_s, n - 1, k)
            self.height_held = np.zeros(k)
        self.unit = np.zeros((k, 8, n))  # standard normals, scaled step by step (fewer operations than up front)
        self.fresh, self.frame_time_s = np.ones((n, k), dtype=bool), np.zeros((n, k))
        for name, width in (("camera_std", 3), ("camera_prop", 3), ("camera_bias", 3), ("imu_std", 2),
                            ("imu_bias", 2)):  # fmt: skip
            setattr(self, name, np.zeros((k, width)))
        self.height_scale, self.alpha = np.ones(k), np.zeros(k)
        for slot in range(k):
            self.load(slot, slot)
        self.frame = np.zeros((k, 3))
        self.m = MeasurementBatch(k)

    def load(self, slot: int, landing: int) -> None:
        """Put ``landing`` (an index into the lists given) in ``slot``: its settings, its draws from its own
        generator, its frame and height-sample tables; it measures its step 0 next."""
        x, steps, seed = self.settings[landing], self.n_steps[landing], self.seeds[landing]
        v = {key: float(values[landing]) for key, values in self._numeric.items()}
        schedule = self.schedules[landing]
        dropped = self._draw(slot, x, steps, seed, schedule)
        self.camera_std[slot] = (v["div_noise_std_per_s"], v["div_noise_std_per_s"], v["ventral_noise_std_per_s"])
        self.camera_prop[slot] = (v["div_noise_prop"], v["div_noise_prop"], v["ventral_noise_prop"])
        self.camera_bias[slot] = (v["div_bias_per_s"], v["div_bias_per_s"], v["ventral_bias_per_s"])
        self.imu_std[slot] = np.radians([v["imu_phi_noise_std_deg"], v["imu_omega_noise_std_dps"]])
        self.imu_bias[slot] = np.radians([v["imu_phi_bias_deg"], v["imu_omega_bias_dps"]])
        delays = schedule.get("camera_delay_s")
        self.camera_delay.load(slot, np.full(3, v["camera_delay_s"]), delays)
        self.imu_delay.load(slot, np.full(2, v["imu_delay_s"]))
        self._frames(slot, v["camera_rate_hz"], v["camera_delay_s"] if delays is None else delays, dropped)
        self.height_scale[slot] = height_factor(x)
        self.alpha[slot] = slope_measured_rad(x, self.alpha_rad[landing])
        if not self.plain_height:
            self._height_tables(slot, x, seed, v)

    def _height_tables(self, slot: int, x: Mapping[str, Any], seed: int, v: Mapping[str, float]) -> None:
        """The height oracle's noise (its own stream), delay line and fresh samples of the slot's landing."""
        noise = height_noise(x, seed, self._n)
        self.height_noise[:, slot] = 0.0 if noise is None else noise
        index = sample_index(v["height_rate_hz"], self.step_s, self._n)
        self.height_fresh[1:, slot] = index[1:] != index[:-1]
        self.height_delay.load(slot, np.array([v["height_delay_s"]]))

    def _frames(self, slot: int, rate_hz: float, delay_s: float | np.ndarray, dropped: np.ndarray) -> None:
        """Which steps bring the slot's landing a fresh frame (a new frame index, not ``dropped``; step 0 always)
        and the capture time of the frame held at every step (its step time less the camera delay, at least 0;
        ``delay_s``: one, or one per step of the landing)."""
        steps = np.arange(self._n)
        index = sample_index(rate_hz, self.step_s, self._n)
        fresh = np.ones(self._n, dtype=bool)
        fresh[1:] = (index[1:] != index[:-1]) & ~dropped[1:]
        if isinstance(delay_s, np.ndarray):  # (a landing shorter than the batch's longest: its last delay after)
            delay_s = np.concatenate([delay_s, np.full(self._n - len(delay_s), delay_s[-1])])[: self._n]
        captured = np.maximum(0.0, steps * self.step_s - delay_s)
        self.fresh[:, slot] = fresh
        self.frame_time_s[:, slot] = captured[np.maximum.accumulate(np.where(fresh, steps, 0))]

    def _draw(self, slot: int, x: Mapping[str, Any], steps: int, seed: int,
              schedule: Mapping[str, np.ndarray]) -> np.ndarray:  # fmt: skip
        """The landing's draws, from its own generator in the one-landing layer's order: additive L, R, ventral;
        proportional L, R, ventral; phi, omega (standard normals, n = steps + 1 each), into the slot's table;
        then frame dropouts (with the ``schedule``'s loss probability per step where it has one), returned
        (which steps drop their frame)."""
        self.unit[slot] = 0.0
        dropped = np.zeros(self._n, dtype=bool)
        if is_ideal(x) and not schedule:
            return dropped  # zero noise and unit gains: truth, as IdealSensing measures it
        rng = np.random.default_rng(seed)
        self.unit[slot, :, : steps + 1] = rng.standard_normal((8, steps + 1))
        dropped[: steps + 1] = rng.random(steps + 1) < schedule.get("dropout_prob", x["dropout_prob"])
        return dropped

    def measure(self, k: int | np.ndarray, rows: np.ndarray) -> MeasurementBatch:
        """The measurements of control step k (one for all slots, or each slot's own) from the truth of that
        step (``rows``: a contract row per slot)."""
        m = self.m
        per_slot = isinstance(k, np.ndarray)
        unit = self.unit[self._slots, :, k] if per_slot else self.unit[:, :, k]
        delayed = self.camera_delay.push(k, rows[:, _CAMERA])
        gain = 1.0 + unit[:, 3:6] * self.camera_prop
        frame = delayed * gain + unit[:, 0:3] * self.camera_std + self.camera_bias
        fresh = self.fresh[k, self._slots] if per_slot else self.fresh[k]
        self.frame = frame if fresh.all() else np.where(fresh[:, None], frame, self.frame)
        m.div_L, m.div_R, m.ventral_flow = self.frame.T
        m.frame_time_s = self.frame_time_s[k, self._slots] if per_slot else self.frame_time_s[k]
        m.new_frame = fresh
        imu = self.imu_delay.push(k, rows[:, _IMU]) + self.imu_bias + unit[:, 6:8] * self.imu_std
        m.phi, m.omega = imu[:, 0], imu[:, 1]
        if self.plain_height:
            m.h = rows[:, _H] * self.height_scale
        else:
            delayed = self.height_delay.push(k, rows[:, _H : _H + 1])[:, 0]
            noise = self.height_noise[k, self._slots] if per_slot else self.height_noise[k]
            value = delayed * self.height_scale + noise
            fresh_h = self.height_fresh[k, self._slots] if per_slot else self.height_fresh[k]
            self.height_held = np.where(fresh_h, value, self.height_held)
            m.h = self.height_held
        m.alpha = self.alpha
        return m
