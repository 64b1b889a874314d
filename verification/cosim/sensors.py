"""Sensor layer between plant truth and the controller: seeded, deterministic camera and IMU imperfections.

Off by default (the paper's ideal sensing). Settings of a scenario's ``[sensors]`` table:

Cameras (applied to div_L, div_R and ventral flow; L and R noise independent):
- ``div_noise_std_per_s`` additive white Gaussian noise [1/s]; ``div_noise_prop`` proportional noise (fraction,
  value * (1 + prop * N(0,1))); ``div_bias_per_s`` constant bias [1/s];
- ``ventral_noise_std_per_s``, ``ventral_noise_prop``, ``ventral_bias_per_s``: the same for ventral flow;
- ``camera_rate_hz``: frame rate (0 = a frame every control step); between frames the last frame is held;
- ``camera_delay_s``: pure delay of the frames (linear interpolation between control samples);
- ``dropout_prob``: probability that a frame is lost (the previous frame is held).
Both may vary over time instead, through ``[inputs.camera_delay_s]`` and ``[inputs.dropout_prob]``
(:mod:`.signals`): the frame of step k is delayed by step k's delay and lost with step k's probability.
Each measurement carries the held frame's capture time (``frame_time_s`` = frame step time - camera delay) and
whether the step brought a new frame (``new_frame``).
IMU: ``imu_phi_noise_std_deg``, ``imu_omega_noise_std_dps``, ``imu_phi_bias_deg``, ``imu_omega_bias_dps``,
``imu_delay_s``.
Oracle inputs of the paper's INDI (shown in reports): ``height_source`` = "truth" (default), "scaled"
(truth * ``height_scale``, a constant height-estimate error) or "none" (no height: the controller receives NaN);
``slope_source`` = "truth" (default), "assumed" (the constant ``slope_assumed_deg``) or "none" (NaN). A built-in
controller that needs a source set to "none" is refused when the scenario loads (:data:`NEEDED_ORACLES`).
The height source, when on, may be realistic too: ``height_noise_std_m`` additive white noise [m],
``height_delay_s`` pure delay (as the cameras'), ``height_rate_hz`` its sample rate (0 = every control step; the
last sample is held between samples). Its noise comes from a stream of its own
(``default_rng([seed, HEIGHT_STREAM])``), so switching it on leaves every other channel's draws as they were.

All random draws are made up front from ``numpy.random.default_rng(seed)`` in a fixed channel order (the
height oracle's from its own stream), so the same scenario and seed give the same measurements on every machine.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...controller.base import Measurements
from ..validation import Fields
from .mapping import ROW_INDEX

NUMERIC_DEFAULTS: dict[str, float] = {  # the numeric settings and their defaults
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
    "height_noise_std_m": 0.0,
    "height_delay_s": 0.0,
    "height_rate_hz": 0.0,
    "slope_assumed_deg": 0.0,
}
_SIGNED = {
    "div_bias_per_s",
    "ventral_bias_per_s",
    "imu_phi_bias_deg",
    "imu_omega_bias_dps",
    "slope_assumed_deg",
}
_CHOICES = {"height_source": ("truth", "scaled", "none"), "slope_source": ("truth", "assumed", "none")}
_DIV_L, _DIV_R, _VENTRAL = ROW_INDEX["div_L"], ROW_INDEX["div_R"], ROW_INDEX["ventral_flow"]
_PHI, _OMEGA, _H = ROW_INDEX["phi"], ROW_INDEX["omega"], ROW_INDEX["h"]


def validate_sensors(table: Mapping[str, Any], source: str = "") -> dict[str, Any]:
    """Validate a ``[sensors]`` table; return the complete settings (defaults filled in)."""
    fields = Fields(source, "sensors.")
    fields.unknown(table, [*NUMERIC_DEFAULTS, *_CHOICES])
    out: dict[str, Any] = {}
    for key, default in NUMERIC_DEFAULTS.items():
        out[key] = fields.number(key, table.get(key, default), ge=None if key in _SIGNED else 0.0)
    out["dropout_prob"] = fields.number("dropout_prob", out["dropout_prob"], ge=0.0, lt=1.0)
    out["height_scale"] = fields.number("height_scale", out["height_scale"], gt=0.0)
    if abs(out["slope_assumed_deg"]) >= 89.0:
        raise fields.fail("slope_assumed_deg", f"must satisfy |slope| < 89 (got {out['slope_assumed_deg']!r})")
    for key, choices in _CHOICES.items():
        out[key] = fields.choice(key, table.get(key, choices[0]), choices)
    return out


NEEDED_ORACLES: dict[str, tuple[str, ...]] = {
    "indi": ("height_source", "slope_source"),
    "pid": ("height_source", "slope_source"),
    "indi-soft": ("height_source", "slope_source"),
}
"""The oracle sources each built-in controller needs (its control effectiveness, its drift allocation, its final
phase): a scenario setting one of them to "none" for it is refused. A user's controller gets NaN and decides."""


HEIGHT_STREAM = 1
"""Second entropy word of the height oracle's random stream (``default_rng([seed, HEIGHT_STREAM])``)."""


def height_noise(settings: Mapping[str, Any], seed: int, n: int) -> np.ndarray | None:
    """The height oracle's noise of ``n`` steps [m] from its own stream, or None without noise."""
    std = settings["height_noise_std_m"]
    if std == 0.0:
        return None
    return np.random.default_rng([seed, HEIGHT_STREAM]).standard_normal(n) * std


def sample_index(rate_hz: Any, step_s: float, n: int) -> np.ndarray:
    """Index of the sample a channel of ``rate_hz`` (0: every step) holds at each of ``n`` control steps: n
    indices for one rate, K x n for the rates of K landings (an array)."""
    steps = np.arange(n)
    rate = np.asarray(rate_hz, dtype=np.float64)[..., None]
    return np.where(rate > 0, np.floor(steps * step_s * rate + 1e-9).astype(np.int64), steps)


def plain_height(settings: Mapping[str, Any]) -> bool:
    """True when the height source is the truth (scaled, or NaN) at every step: no noise, delay or rate."""
    return all(settings[k] == 0.0 for k in ("height_noise_std_m", "height_delay_s", "height_rate_hz"))


def check_oracles(controller_name: str, settings: Mapping[str, Any], source: str = "") -> None:
    """Raise ConfigError (one line) when a built-in controller would fly without an oracle input it needs."""
    from slopeland.errors import ConfigError

    for key in NEEDED_ORACLES.get(controller_name, ()):
        if settings[key] == "none":
            where = f"{source}: " if source else ""
            raise ConfigError(f'{where}sensors.{key} = "none": the controller {controller_name!r} needs it (it '
                              "uses the height and the slope sources)")  # fmt: skip


def height_factor(settings: Mapping[str, Any]) -> float:
    """What the height source is of the truth: ``height_scale`` when "scaled", NaN when "none", else 1."""
    source = settings["height_source"]
    return settings["height_scale"] if source == "scaled" else math.nan if source == "none" else 1.0


def slope_measured_rad(settings: Mapping[str, Any], alpha_rad: float) -> float:
    """The slope source [rad]: the terrain's ``alpha_rad`` ("truth"), the assumed slope, or NaN ("none")."""
    source = settings["slope_source"]
    if source == "truth":
        return alpha_rad
    return math.nan if source == "none" else math.radians(settings["slope_assumed_deg"])


STOCHASTIC = ("div_noise_std_per_s", "div_noise_prop", "ventral_noise_std_per_s", "ventral_noise_prop", "dropout_prob",
              "imu_phi_noise_std_deg", "imu_omega_noise_std_dps", "height_noise_std_m")  # fmt: skip
"""The settings that draw from the scenario's seed: with all of them 0 every seed flies the same landing."""


def uses_seed(settings: Mapping[str, Any]) -> bool:
    """True when a channel draws random numbers (:data:`STOCHASTIC`; missing keys are their default, 0)."""
    return any(settings.get(k, 0.0) != 0.0 for k in STOCHASTIC)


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


class _VaryingDelayLine(_DelayLine):
    """Pure delay by a delay that changes from step to step (``delays_s``: step k's), interpolated as
    :class:`_DelayLine` interpolates its fixed one."""

    __slots__ = ("fracs", "lags")

    def __init__(self, delays_s: np.ndarray, step_s: float, n: int) -> None:
        super().__init__(0.0, step_s, n)
        lag = delays_s / step_s
        self.lags = np.floor(lag).astype(int).tolist()
        self.fracs = (lag - np.floor(lag)).tolist()

    def push(self, k: int, value: float) -> float:
        self.lag, self.frac = self.lags[k], self.fracs[k]
        return super().push(k, value)


class IdealSensing:
    """The paper's ideal sensing: every measurement is plant truth (the slope source is the scenario's slope);
    every step is a new camera frame captured at the step's own time."""

    __slots__ = ("alpha", "step_s")

    def __init__(self, alpha_rad: float, step_s: float) -> None:
        self.alpha = alpha_rad
        self.step_s = step_s

    def measure(self, k: int, row: Sequence[float], m: Measurements) -> None:
        """Fill ``m`` with step k's truth from the contract row ``row``."""
        m.frame_time_s = k * self.step_s
        m.new_frame = True
        m.div_L = row[_DIV_L]
        m.div_R = row[_DIV_R]
        m.ventral_flow = row[_VENTRAL]
        m.phi = row[_PHI]
        m.omega = row[_OMEGA]
        m.h = row[_H]
        m.alpha = self.alpha


class SensorLayer:
    """Turns plant truth at step k (a contract row) into the controller's :class:`Measurements` (in place)."""

    def __init__(self, settings: Mapping[str, Any], step_s: float, n_steps: int, seed: int, *,
                 alpha_rad: float = 0.0, schedules: Mapping[str, np.ndarray] | None = None) -> None:  # fmt: skip
        """``schedules``: the sensor settings that vary over time, per step (``camera_delay_s``,
        ``dropout_prob``; :func:`~.signals.sensor_schedules`), in place of those of ``settings``."""
        s = dict(settings)
        schedules = schedules or {}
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
        self.dropped = (rng.random(n) < schedules.get("dropout_prob", s["dropout_prob"])).tolist()
        self.frame_index = sample_index(s["camera_rate_hz"], step_s, n).tolist()
        delays = schedules.get("camera_delay_s")
        self.cam_delay = [_DelayLine(s["camera_delay_s"], step_s, n_steps) if delays is None
                          else _VaryingDelayLine(delays, step_s, n_steps) for _ in range(3)]  # fmt: skip
        self.cam_delays_s = None if delays is None else delays.tolist()
        self.imu_delay = [_DelayLine(s["imu_delay_s"], step_s, n_steps) for _ in range(2)]
        self.div_bias = s["div_bias_per_s"]
        self.ventral_bias = s["ventral_bias_per_s"]
        self.phi_bias = math.radians(s["imu_phi_bias_deg"])
        self.omega_bias = math.radians(s["imu_omega_bias_dps"])
        self.height_scale = height_factor(s)
        self.alpha = slope_measured_rad(s, alpha_rad)
        self.plain_height = plain_height(s)
        noise = height_noise(s, seed, n)
        self.height_noise = [0.0] * n if noise is None else noise.tolist()
        self.height_index = sample_index(s["height_rate_hz"], step_s, n).tolist()
        self.height_delay = _DelayLine(s["height_delay_s"], step_s, n_steps)
        self.height_held = 0.0
        self.frame = (0.0, 0.0, 0.0)
        self.step_s = step_s
        self.cam_delay_s = s["camera_delay_s"]
        self.frame_time_s = 0.0

    def measure(self, k: int, row: Sequence[float], m: Measurements) -> None:
        """Fill ``m`` with the measurements of control step k from the truth of that step (a contract row)."""
        dL = self.cam_delay[0].push(k, row[_DIV_L])
        dR = self.cam_delay[1].push(k, row[_DIV_R])
        dV = self.cam_delay[2].push(k, row[_VENTRAL])
        new_frame = k == 0 or self.frame_index[k] != self.frame_index[k - 1]
        fresh = new_frame and (k == 0 or not self.dropped[k])
        if fresh:
            # capture instant of the delayed samples (the delay line holds the first sample before t = delay)
            delay_s = self.cam_delay_s if self.cam_delays_s is None else self.cam_delays_s[k]
            self.frame_time_s = max(0.0, k * self.step_s - delay_s)
            self.frame = (
                dL * self.prop_L[k] + self.noise_L[k] + self.div_bias,
                dR * self.prop_R[k] + self.noise_R[k] + self.div_bias,
                dV * self.prop_V[k] + self.noise_V[k] + self.ventral_bias,
            )
        m.div_L, m.div_R, m.ventral_flow = self.frame
        m.frame_time_s, m.new_frame = self.frame_time_s, fresh
        m.phi = self.imu_delay[0].push(k, row[_PHI]) + self.phi_bias + self.noise_phi[k]
        m.omega = self.imu_delay[1].push(k, row[_OMEGA]) + self.omega_bias + self.noise_omega[k]
        m.h = row[_H] * self.height_scale if self.plain_height else self._height(k, row[_H])
        m.alpha = self.alpha

    def _height(self, k: int, h_m: float) -> float:
        """The height source of step k from the truth ``h_m``: delayed, scaled, noisy, held between samples."""
        delayed = self.height_delay.push(k, h_m)
        if k == 0 or self.height_index[k] != self.height_index[k - 1]:
            self.height_held = delayed * self.height_scale + self.height_noise[k]
        return self.height_held


def make_sensing(settings: Mapping[str, Any], step_s: float, n_steps: int, seed: int, alpha_rad: float,
                 schedules: Mapping[str, np.ndarray] | None = None) -> IdealSensing | SensorLayer:  # fmt: skip
    """The measurement source of a run: ideal (truth) when the settings change nothing and no setting varies
    over time (``schedules``), else the sensor layer."""
    if is_ideal(settings) and not schedules:
        return IdealSensing(alpha_rad, step_s)
    return SensorLayer(settings, step_s, n_steps, seed, alpha_rad=alpha_rad, schedules=schedules)
