"""Sensor layer between plant truth and the controller: seeded, deterministic camera and IMU imperfections.

Off by default (the paper's ideal sensing). Settings of a scenario's ``[sensors]`` table:

Cameras (applied to div_L, div_R and ventral flow; L and R noise independent):
- ``div_noise_std_per_s`` additive white Gaussian noise [1/s]; ``div_noise_prop`` proportional noise (fraction,
  value * (1 + prop * N(0,1))); ``div_bias_per_s`` constant bias [1/s];
- ``ventral_noise_std_per_s``, ``ventral_noise_prop``, ``ventral_bias_per_s``: the same for ventral flow;
- ``camera_rate_hz``: frame rate (0 = a frame every control step); between frames the last frame is held;
- ``camera_delay_s``: pure delay of the frames (linear interpolation between control samples);
- ``dropout_prob``: probability that a frame is lost (the previous frame is held).
Each measurement carries the held frame's capture time (``frame_time_s`` = frame step time - camera delay) and
whether the step brought a new frame (``new_frame``).
IMU: ``imu_phi_noise_std_deg``, ``imu_omega_noise_std_dps``, ``imu_phi_bias_deg``, ``imu_omega_bias_dps``,
``imu_delay_s``.
Oracle inputs of the paper's INDI (shown in reports): ``height_source`` = "truth" (default) or "scaled"
(truth * ``height_scale``, a constant height-estimate error); ``slope_source`` = "truth" (default) or "assumed"
(the constant ``slope_assumed_deg``).

All random draws are made up front from ``numpy.random.default_rng(seed)`` in a fixed channel order, so the
same scenario and seed give the same measurements on every machine.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from slopeland.controller.base import Measurements
from slopeland.errors import ConfigError

_NUMERIC: dict[str, float] = {
    "div_noise_std_per_s": 0.0,
    "div_noise_prop": 0.0,
    "div_bias_per_s": 0.0,
    "ventral_noise_std_per_s": 0.0,
    "ventral_noise_prop": 0.0,
    "ventral_bias_per_s": 0.0,
    "camera_rate_hz": 0.0,
    "camera_delay_s": 0.0,
    "dropout_prob": 0.0,
    "imu_phi_noise_std_deg": 0.0,
    "imu_omega_noise_std_dps": 0.0,
    "imu_phi_bias_deg": 0.0,
    "imu_omega_bias_dps": 0.0,
    "imu_delay_s": 0.0,
    "height_scale": 1.0,
    "slope_assumed_deg": 0.0,
}
_SIGNED = {
    "div_bias_per_s",
    "ventral_bias_per_s",
    "imu_phi_bias_deg",
    "imu_omega_bias_dps",
    "slope_assumed_deg",
}
_CHOICES = {"height_source": ("truth", "scaled"), "slope_source": ("truth", "assumed")}


def validate_sensors(table: Mapping[str, Any], source: str = "") -> dict[str, Any]:
    """Validate a ``[sensors]`` table; return the complete settings (defaults filled in)."""
    where = f"{source}: sensors." if source else "sensors."
    unknown = sorted(set(table) - set(_NUMERIC) - set(_CHOICES))
    if unknown:
        raise ConfigError(f"{where}{unknown[0]}: unknown key (allowed: {', '.join(sorted([*_NUMERIC, *_CHOICES]))})")
    out: dict[str, Any] = {}
    for key, default in _NUMERIC.items():
        value = table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(f"{where}{key}: must be a finite number (got {value!r})")
        if key not in _SIGNED and value < 0:
            raise ConfigError(f"{where}{key}: must be >= 0 (got {value!r})")
        out[key] = float(value)
    if out["dropout_prob"] >= 1.0:
        raise ConfigError(f"{where}dropout_prob: must be in [0, 1) (got {out['dropout_prob']!r})")
    if out["height_scale"] <= 0.0:
        raise ConfigError(f"{where}height_scale: must be > 0 (got {out['height_scale']!r})")
    if abs(out["slope_assumed_deg"]) >= 89.0:
        raise ConfigError(f"{where}slope_assumed_deg: must satisfy |slope| < 89 (got {out['slope_assumed_deg']!r})")
    for key, choices in _CHOICES.items():
        value = table.get(key, choices[0])
        if value not in choices:
            raise ConfigError(f"{where}{key}: must be one of {', '.join(choices)} (got {value!r})")
        out[key] = value
    return out


def is_ideal(settings: Mapping[str, Any]) -> bool:
    """True when the settings leave every measurement equal to plant truth."""
    defaults = validate_sensors({})
    return all(settings.get(k, v) == v for k, v in defaults.items())


class _DelayLine:
    """Pure delay of a sampled signal by ``delay_s`` (fractional samples by linear interpolation)."""

    __slots__ = ("frac", "history", "lag")

    def __init__(self, delay_s: float, step_s: float, n: int) -> None:
        lag = delay_s / step_s
        self.lag = math.floor(lag)
        self.frac = lag - self.lag
        self.history = [0.0] * (n + 1)

    def push(self, k: int, value: float) -> float:
        h = self.history
        h[k] = value
        i = k - self.lag
        if i <= 0:
            return h[0]
        return h[i] if self.frac == 0.0 else h[i] + self.frac * (h[i - 1] - h[i])


class SensorLayer:
    """Turns plant truth at step k into the controller's :class:`Measurements` (in place)."""

    def __init__(self, settings: Mapping[str, Any], step_s: float, n_steps: int, seed: int) -> None:
        s = dict(settings)
        self.s = s
        n = n_steps + 1
        rng = np.random.default_rng(seed)
        # Fixed draw order: L, R, ventral additive; L, R, ventral proportional; phi, omega; frame dropouts.
        draws = rng.standard_normal((8, n))
        self.noise_L = (draws[0] * s["div_noise_std_per_s"]).tolist()
        self.noise_R = (draws[1] * s["div_noise_std_per_s"]).tolist()
        self.noise_V = (draws[2] * s["ventral_noise_std_per_s"]).tolist()
        self.prop_L = (1.0 + draws[3] * s["div_noise_prop"]).tolist()
        self.prop_R = (1.0 + draws[4] * s["div_noise_prop"]).tolist()
        self.prop_V = (1.0 + draws[5] * s["ventral_noise_prop"]).tolist()
        self.noise_phi = (draws[6] * math.radians(s["imu_phi_noise_std_deg"])).tolist()
        self.noise_omega = (draws[7] * math.radians(s["imu_omega_noise_std_dps"])).tolist()
        self.dropped = (rng.random(n) < s["dropout_prob"]).tolist()
        rate = s["camera_rate_hz"]
        self.frame_index = [math.floor(k * step_s * rate + 1e-9) if rate > 0 else k for k in range(n)]
        self.cam_delay = [_DelayLine(s["camera_delay_s"], step_s, n_steps) for _ in range(3)]
        self.imu_delay = [_DelayLine(s["imu_delay_s"], step_s, n_steps) for _ in range(2)]
        self.div_bias = s["div_bias_per_s"]
        self.ventral_bias = s["ventral_bias_per_s"]
        self.phi_bias = math.radians(s["imu_phi_bias_deg"])
        self.omega_bias = math.radians(s["imu_omega_bias_dps"])
        self.height_scale = s["height_scale"] if s["height_source"] == "scaled" else 1.0
        self.alpha_assumed = math.radians(s["slope_assumed_deg"]) if s["slope_source"] == "assumed" else None
        self.frame = (0.0, 0.0, 0.0)
        self.step_s = step_s
        self.cam_delay_s = s["camera_delay_s"]
        self.frame_time_s = 0.0

    def measure(
        self,
        k: int,
        div_L: float,
        div_R: float,
        ventral_flow: float,
        phi: float,
        omega: float,
        h: float,
        alpha: float,
        m: Measurements,
    ) -> None:
        """Fill ``m`` with the measurements of control step k from the truth values of that step."""
        dL = self.cam_delay[0].push(k, div_L)
        dR = self.cam_delay[1].push(k, div_R)
        dV = self.cam_delay[2].push(k, ventral_flow)
        new_frame = k == 0 or self.frame_index[k] != self.frame_index[k - 1]
        fresh = new_frame and (k == 0 or not self.dropped[k])
        if fresh:
            # capture instant of the delayed samples (the delay line holds the first sample before t = delay)
            self.frame_time_s = max(0.0, k * self.step_s - self.cam_delay_s)
            self.frame = (
                dL * self.prop_L[k] + self.noise_L[k] + self.div_bias,
                dR * self.prop_R[k] + self.noise_R[k] + self.div_bias,
                dV * self.prop_V[k] + self.noise_V[k] + self.ventral_bias,
            )
        m.div_L, m.div_R, m.ventral_flow = self.frame
        m.frame_time_s, m.new_frame = self.frame_time_s, fresh
        m.phi = self.imu_delay[0].push(k, phi) + self.phi_bias + self.noise_phi[k]
        m.omega = self.imu_delay[1].push(k, omega) + self.omega_bias + self.noise_omega[k]
        m.h = h * self.height_scale
        m.alpha = alpha if self.alpha_assumed is None else self.alpha_assumed
