"""The sensor layer over K landings flown in lockstep (issue 22's batched path): one array operation per channel
and step for all K, each landing with its own settings, seed, step count and slope.

It computes what :class:`~slopeland.verification.cosim.sensors.SensorLayer` computes for one landing (the module
docstring there lists the settings), in the same order of floating-point operations, so that landing i of a
batch measures bit for bit what it measures alone (tests/test_sensors.py flies both). Each landing's noise is
drawn up front from its own ``numpy.random.default_rng(seed)`` in the one-landing layer's channel order; a landing
whose settings change nothing (the paper's ideal sensing) draws nothing and measures plant truth, as
:class:`~slopeland.verification.cosim.sensors.IdealSensing` does.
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
    """Pure delays of sampled signals, one line per (landing, channel): lag ``delay_s / step_s`` samples, the
    fractional part by linear interpolation, the first sample held before the delay has passed. Lines without
    delay pass their samples through; a batch without any delay keeps no history."""

    def __init__(self, delays_s: np.ndarray, step_s: float, n: int) -> None:
        lag = (delays_s / step_s).ravel()  # (K, channels) flattened: one take per gather
        self.shape = delays_s.shape
        self.any = bool(lag.any())
        self.lag = np.floor(lag).astype(np.int64)
        self.lag_max = int(self.lag.max()) if lag.size else 0
        self.frac = lag - self.lag
        self.exact = self.frac == 0.0
        self.all_exact = bool(self.exact.all())
        self.width = lag.size
        self.lines = np.arange(lag.size)
        self.offset = self.lines - self.lag * lag.size
        """Where line j's sample of step k is, less k * width (once every line has passed its delay)."""
        self.history = np.zeros((n + 1) * lag.size if self.any else 0)

    def push(self, k: int, values: np.ndarray) -> np.ndarray:
        """Store step k's samples (K, channels); the delayed samples of step k."""
        if not self.any:
            return values
        h, w = self.history, self.width
        h[k * w : (k + 1) * w] = values.ravel()
        if k > self.lag_max:  # every line has passed its delay: index arithmetic once, no clipping
            at = h.take(self.offset + k * w)
            if not self.all_exact:
                before = h.take(self.offset + (k - 1) * w)
                at = np.where(self.exact, at, at + self.frac * (before - at))
            return at.reshape(self.shape)
        i = k - self.lag
        at = h.take(np.maximum(i, 0) * w + self.lines)
        if not self.all_exact:
            before = h.take(np.maximum(i - 1, 0) * w + self.lines)
            at = np.where(self.exact, at, at + self.frac * (before - at))
        return np.where(i <= 0, h[:w], at).reshape(self.shape)


class SensorBatch:
    """Turns the K landings' plant truth at step k (contract rows, K x outputs) into their measurements."""

    def __init__(self, settings: Sequence[Mapping[str, Any]], step_s: float, n_steps: Sequence[int],
                 seeds: Sequence[int], alpha_rad: Sequence[float]) -> None:  # fmt: skip
        k, n = len(settings), max(n_steps) + 1
        self.step_s = step_s
        s = {key: np.array([float(x[key]) for x in settings]) for key in NUMERIC_DEFAULTS}
        self._draw(settings, n_steps, seeds, n, s)
        self._frames(s["camera_rate_hz"], s["camera_delay_s"], n)
        self.camera_delay = _DelayLines(np.repeat(s["camera_delay_s"][:, None], 3, axis=1), step_s, n - 1)
        self.imu_delay = _DelayLines(np.repeat(s["imu_delay_s"][:, None], 2, axis=1), step_s, n - 1)
        self.camera_bias = np.stack([s["div_bias_per_s"], s["div_bias_per_s"], s["ventral_bias_per_s"]], axis=1)
        self.imu_bias = np.stack([np.radians(s["imu_phi_bias_deg"]), np.radians(s["imu_omega_bias_dps"])], axis=1)
        self.height_scale = np.array([height_factor(x) for x in settings])
        self._height_tables(settings, seeds, n, s)
        self.alpha = np.array([slope_measured_rad(x, a) for x, a in zip(settings, alpha_rad, strict=True)])
        self.frame = np.zeros((k, 3))
        self.m = MeasurementBatch(k)

    def _height_tables(self, settings: Sequence[Mapping[str, Any]], seeds: Sequence[int], n: int,
                       s: Mapping[str, np.ndarray]) -> None:  # fmt: skip
        """The height oracle's noise (its own stream per landing), delay line and fresh samples, when any landing
        has them (``plain``: none has)."""
        self.plain_height = all(plain_height(x) for x in settings)
        if self.plain_height:
            return
        k = len(settings)
        self.height_noise = np.zeros((n, k))
        for i, (x, seed) in enumerate(zip(settings, seeds, strict=True)):
            noise = height_noise(x, seed, n)
            if noise is not None:
                self.height_noise[:, i] = noise
        index = sample_index(s["height_rate_hz"], self.step_s, n)
        self.height_fresh = np.ones((n, k), dtype=bool)
        self.height_fresh[1:] = (index[:, 1:] != index[:, :-1]).T
        self.height_delay = _DelayLines(s["height_delay_s"][:, None], self.step_s, n - 1)
        self.height_held = np.zeros(k)

    def _frames(self, rate_hz: np.ndarray, delay_s: np.ndarray, n: int) -> None:
        """Which steps bring each landing a fresh frame (a new frame index, not dropped; step 0 always) and the
        capture time of the frame held at every step (its step time less the camera delay, at least 0), as
        (steps, K) tables; ``all_fresh[k]``: every landing's frame is fresh at step k."""
        steps = np.arange(n)
        index = sample_index(rate_hz, self.step_s, n)
        fresh = np.ones(index.shape, dtype=bool)
        fresh[:, 1:] = (index[:, 1:] != index[:, :-1]) & ~self.dropped[:, 1:]
        captured = np.maximum(0.0, steps[None, :] * self.step_s - delay_s[:, None])
        last_fresh = np.maximum.accumulate(np.where(fresh, steps[None, :], 0), axis=1)
        self.fresh = np.ascontiguousarray(fresh.T)
        self.frame_time_s = np.ascontiguousarray(np.take_along_axis(captured, last_fresh, axis=1).T)
        self.all_fresh = self.fresh.all(axis=1).tolist()

    def _draw(self, settings: Sequence[Mapping[str, Any]], n_steps: Sequence[int], seeds: Sequence[int], n: int,
              s: Mapping[str, np.ndarray]) -> None:  # fmt: skip
        """Each landing's draws, from its own generator in the one-landing layer's order: additive L, R, ventral;
        proportional L, R, ventral; phi, omega (standard normals, n_i = steps + 1 each); then frame dropouts."""
        k = len(settings)
        unit = np.zeros((k, 8, n))
        self.dropped = np.zeros((k, n), dtype=bool)
        for i, (x, steps, seed) in enumerate(zip(settings, n_steps, seeds, strict=True)):
            if is_ideal(x):
                continue  # zero noise and unit gains: truth, as IdealSensing measures it
            rng = np.random.default_rng(seed)
            unit[i, :, : steps + 1] = rng.standard_normal((8, steps + 1))
            self.dropped[i, : steps + 1] = rng.random(steps + 1) < x["dropout_prob"]
        self.unit = unit  # (K, 8, n): scaled step by step (fewer operations than scaling every step up front)
        self.camera_std = np.stack([s["div_noise_std_per_s"], s["div_noise_std_per_s"], s["ventral_noise_std_per_s"]],
                                   axis=1)  # fmt: skip
        self.camera_prop = np.stack([s["div_noise_prop"], s["div_noise_prop"], s["ventral_noise_prop"]], axis=1)
        self.imu_std = np.stack([np.radians(s["imu_phi_noise_std_deg"]), np.radians(s["imu_omega_noise_std_dps"])],
                                axis=1)  # fmt: skip

    def measure(self, k: int, rows: np.ndarray) -> MeasurementBatch:
        """The measurements of control step k from the truth of that step (``rows``: K contract rows)."""
        m = self.m
        unit = self.unit[:, :, k]
        delayed = self.camera_delay.push(k, rows[:, _CAMERA])
        gain = 1.0 + unit[:, 3:6] * self.camera_prop
        frame = delayed * gain + unit[:, 0:3] * self.camera_std + self.camera_bias
        fresh = self.fresh[k]
        self.frame = frame if self.all_fresh[k] else np.where(fresh[:, None], frame, self.frame)
        m.div_L, m.div_R, m.ventral_flow = self.frame.T
        m.frame_time_s, m.new_frame = self.frame_time_s[k], fresh
        imu = self.imu_delay.push(k, rows[:, _IMU]) + self.imu_bias + unit[:, 6:8] * self.imu_std
        m.phi, m.omega = imu[:, 0], imu[:, 1]
        if self.plain_height:
            m.h = rows[:, _H] * self.height_scale
        else:
            delayed = self.height_delay.push(k, rows[:, _H : _H + 1])[:, 0]
            value = delayed * self.height_scale + self.height_noise[k]
            self.height_held = np.where(self.height_fresh[k], value, self.height_held)
            m.h = self.height_held
        m.alpha = self.alpha
        return m
