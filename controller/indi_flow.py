"""``indi-flow``: :mod:`.indi_soft` flown on the vehicle's own height and slope, never the oracle's (issue 23).

Each step the controller estimates the height and the slope from the cameras, the IMU and its own thrust
(:mod:`.flow_scale`): the height scale fitted over the descent's camera frames, each at its capture instant with
the model's velocity change to then (:meth:`~.estimator.FlowEstimator.model_velocity_change`), and carried along
the divergence's integral; the slope fitted over the frames until the roll starts, each with the IMU of its
capture instant. It records them as signals (``h_est``, ``h_est_sigma``, ``alpha_est``, ``alpha_est_sigma``) and
replaces the oracle inputs of the measurements (``h``, ``alpha``) with them, so the descent, the final-phase
trigger, the touchdown plan and the effectiveness all run on them. Until the flows identify the height (its
sigma under ``h_identified_rel`` of it) the controller assumes ``h_prior_m`` carried along the divergence's
integral; until they identify the slope (sigma under ``alpha_identified_deg``) it assumes ``alpha_prior_deg``. The
estimates come from the frames before this step's (the height carried on to the step from the last of them at
its divergence). Whatever the scenario's oracle sources are, it reads neither.

**Descent reference.** The descent tracks the setpoint only where the vehicle can: a constant divergence
theta at height h is a deceleration theta^2 h (h = h0 exp(theta t)), which the thrust bounds by
(u1_max/m - g), so the reference is limited to |theta| <= sqrt(f (u1_max/m - g)/h); and it leads the estimated
divergence downwards by at most f g/(k1 h): the law asks for y1_dot = k1 (ref - y1), an acceleration of that
times h, and with no thrust the vehicle gains only g (so a start from rest ramps in, where a step would ask for
a negative thrust). ``f`` is ``reference_thrust_fraction``; the height is the controller's own. Where neither
binds the reference is the setpoint (the default set's landings fly as without it); it is the signal
``y1_ref`` (held at its last value after the descent), and where it departs from the setpoint the tracking
requirements, which read the setpoint, say so.

**Safe envelope.** The vehicle lands on slopes up to ``max_slope_deg``. During the descent (above the
final-phase height) it aborts as soon as its slope fit (of ``abort_min_frames`` frames or more: a scatter of
a few frames says nothing) is confidently steeper: |tan(alpha_est)| -
``abort_sigmas`` sigma_tan > tan(``max_slope_deg``), in tan(alpha) where the fit's errors are Gaussian (the
sigma in angle is the linearisation at the estimate, which squeezes the interval of a steep, poorly determined
fit). Then the ``abort`` event (signal ``abort`` 0 -> 1), a climb at ``abort_climb_mps`` world vertical speed for
``abort_climb_s`` and a hover (INDI on the estimated vertical speed, the final phase's law, the roll held
level); no final phase after an abort. An unidentified slope is no reason to abort: the landing goes on on the
prior (docs/controller.md).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, ClassVar

from .base import Measurements
from .config import IndiFlowConfig
from .flow_scale import HeightScale, SlopeFit
from .indi_soft import IndiSoftController
from .stepper import StepInputs
from .touchdown import attitude_hold_Nm

IMU_ROWS = 32
"""Control instants of IMU readings kept to pair each camera frame with the roll of its capture instant: 0.3 s
at the 100 Hz default rate, beyond the longest camera delay the sensor layer is run with."""


class IndiFlowController(IndiSoftController):
    """``indi-soft`` on its own height and slope estimates."""

    config_type: ClassVar[type[IndiFlowConfig]] = IndiFlowConfig
    config: IndiFlowConfig
    law_signals: ClassVar[tuple[str, ...]] = (*IndiSoftController.law_signals, "h_est", "h_est_sigma", "alpha_est",
                                              "alpha_est_sigma", "abort", "y1_ref")  # fmt: skip
    event_names: ClassVar[tuple[str, ...]] = (*IndiSoftController.event_names, "abort")

    def _configure_law(self) -> None:
        super()._configure_law()
        self._scale = HeightScale()
        self._slope = SlopeFit(self.config.b_c_m)
        self._imu: deque[tuple[float, float, float]] = deque(maxlen=IMU_ROWS)
        self._m = Measurements()
        self._phi_cmd = IndiSoftController.law_signals.index("phi_cmd")  # (vz_ref follows it)

    def _reset_law(self) -> None:
        super()._reset_law()
        self._abort_t0_s: float | None = None
        self._y1_ref = math.nan

    def _descent_reference(self, x: StepInputs, y1_per_s: float) -> float:
        """The setpoint within what the thrust can track at the estimated height, and no further below the
        estimated divergence than the vehicle can follow (module docstring)."""
        cfg = self.config
        f, h = cfg.reference_thrust_fraction, x.h_m
        steady = -math.sqrt(f * max(cfg.u1_max_N / cfg.m_kg - cfg.g_mps2, 0.0) / h)
        lead = y1_per_s - f * cfg.g_mps2 / (cfg.k1_per_s * h)
        self._y1_ref = max(cfg.setpoint_per_s, steady, lead) if cfg.setpoint_per_s < 0.0 else cfg.setpoint_per_s
        return self._y1_ref

    def reset(self, t0_s: float, measurements: Measurements) -> None:
        """Start on the priors."""
        cfg = self.config
        super().reset(t0_s, self._own(measurements, cfg.h_prior_m, math.radians(cfg.alpha_prior_deg)))
        self._scale.reset(t0_s, 0.5 * (measurements.div_L + measurements.div_R))
        self._slope.reset()
        self._imu.clear()

    def step(self, t_s: float, measurements: Measurements) -> tuple[float, float]:
        return super().step(t_s, self._own(measurements, *self._estimates(t_s)))

    def _sense(self, t_s: float, m: Measurements) -> StepInputs:
        """The ``indi-soft`` stage, then this step's frame into the estimates."""
        final, rolling = self._final, self._roll is not None  # (as they were when the frame arrived)
        x = super()._sense(t_s, m)
        self._imu.append((t_s, m.phi, m.omega))
        if m.new_frame:
            t_f = min(m.frame_time_s, t_s)
            self._scale.update(t_f, x.y1, self._estimator.model_velocity_change(t_f), fit=not final)
            if not rolling:
                _, phi_f, omega_f = self._imu_at(t_f, t_s, x.dt_s)
                self._slope.update(self._scale.h_m, x.y1, x.y2, phi_f, omega_f)
        return x

    def _advance_phase(self, t_s: float, m: Measurements, x: StepInputs) -> None:
        """Abort when the slope is confidently beyond the envelope (only above the final phase), else the
        ``indi-soft`` phases; after an abort, none."""
        if self._abort_t0_s is None and not self._final and self._beyond_envelope():
            self._abort_t0_s = t_s
        if self._abort_t0_s is None:
            super()._advance_phase(t_s, m, x)

    def _beyond_envelope(self) -> bool:
        """The slope is steeper than max_slope_deg at ``abort_sigmas`` of the fit (in tan(alpha), where the fit's
        errors are Gaussian: |tan| - k sigma_tan > tan(max_slope)); False before ``abort_min_frames`` frames."""
        cfg, slope = self.config, self._slope
        if slope.instants < cfg.abort_min_frames:
            return False
        lower_tan = abs(slope.tan_alpha) - cfg.abort_sigmas * slope.sigma_tan
        return lower_tan > math.tan(math.radians(cfg.max_slope_deg))  # (NaN: False)

    def _increments(self, x: StepInputs) -> tuple[float, float, float, float, tuple[Any, ...]]:
        base1, du1, base2, du2, values = super()._increments(x)
        h, sigma_h = self._scale.predicted(x.t_s)
        estimates = (h, sigma_h, self._slope.alpha_rad, self._slope.sigma_rad)
        if self._abort_t0_s is not None:
            du1, du2, v_ref = self._abort_law(x)
            values = (*values[: self._phi_cmd], 0.0, v_ref, *values[self._phi_cmd + 2 :])
        return base1, du1, base2, du2, (*values, *(v if math.isfinite(v) else math.nan for v in estimates),
                                        float(self._abort_t0_s is not None), self._y1_ref)  # fmt: skip

    def _abort_law(self, x: StepInputs) -> tuple[float, float, float]:
        """(du1 [N], u2 [N.m], vertical speed reference [m/s, up]) after an abort: the climb then the hover on
        the final phase's vertical-speed INDI, the roll held level."""
        cfg, m = self.config, x.m
        climbing = x.t_s - (self._abort_t0_s or 0.0) < cfg.abort_climb_s
        v_ref = cfg.abort_climb_mps if climbing else 0.0
        u2 = attitude_hold_Nm(m.phi, m.omega, cfg.attitude_hold_kp_per_s2, cfg.attitude_hold_kd_per_s, cfg.Ixx_kgm2)
        return self._vertical_speed_increment(v_ref, cfg.k_vz_per_s, m.phi), u2, v_ref

    def _estimates(self, t_s: float) -> tuple[float, float]:
        """(height [m], slope [rad]) to fly on at ``t_s``: the estimates once identified (the height carried on
        from the last frame at its divergence), else the priors."""
        cfg, scale, slope = self.config, self._scale, self._slope
        h, sigma_h = scale.predicted(t_s)
        if not (math.isfinite(h) and sigma_h < cfg.h_identified_rel * h):
            h = cfg.h_prior_m * scale.shape(t_s)
        identified = math.isfinite(slope.alpha_rad) and slope.sigma_rad < math.radians(cfg.alpha_identified_deg)
        return h, slope.alpha_rad if identified else math.radians(cfg.alpha_prior_deg)

    def _imu_at(self, t_f: float, t_s: float, dt_s: float) -> tuple[float, float, float]:
        """The IMU row of the control instant nearest ``t_f`` (the instants are a period apart)."""
        back = round((t_s - t_f) / dt_s) if dt_s > 0.0 else 0
        return self._imu[-1 - min(back, len(self._imu) - 1)]

    def _own(self, m: Measurements, h_m: float, alpha_rad: float) -> Measurements:
        """``m`` with the oracle inputs replaced (one object, refilled)."""
        own = self._m
        for name in Measurements.__slots__:
            setattr(own, name, getattr(m, name))
        own.h, own.alpha = h_m, alpha_rad
        return own
