"""``indi-flow`` over K landings flown in lockstep (:class:`~.indi_flow.IndiFlowController` on arrays, issue 22).

``indi-soft``'s batched form (:mod:`.lockstep_soft`) on each landing's own height and slope: before each step the
oracle inputs of the measurements are replaced by the estimates of the frames before it (or the priors until the
flows identify them), each frame a landing's camera brings goes into its height-scale and slope fits
(:mod:`.flow_scale_batch`) at its capture instant with the IMU of that instant, and a landing whose slope fit is
confidently beyond ``max_slope_deg`` aborts (climb, then hover) while the others fly on. The one-landing
controller's module docstring gives the law; what a branch per landing decides there is a mask here.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np

from .config import IndiFlowConfig
from .flow_scale_batch import HeightScaleBatch, SlopeFitBatch
from .indi_flow import IMU_ROWS, IndiFlowController
from .indi_soft import IndiSoftController
from .lockstep_soft import LockstepIndiSoft
from .touchdown import attitude_hold_Nm

__all__ = ["LockstepIndiFlow"]

_PHI_CMD = IndiSoftController.law_signals.index("phi_cmd")  # (vz_ref follows it)
_MEASURED = ("alpha", "div_L", "div_R", "frame_time_s", "h", "new_frame", "omega", "phi", "ventral_flow")


class LockstepIndiFlow(LockstepIndiSoft):
    """:class:`~.indi_flow.IndiFlowController` over K landings."""

    config_type: ClassVar[type[IndiFlowConfig]] = IndiFlowConfig
    law_signals: ClassVar[tuple[str, ...]] = IndiFlowController.law_signals
    event_names: ClassVar[tuple[str, ...]] = IndiFlowController.event_names

    def _configure_law(self) -> None:
        super()._configure_law()
        k = self.k
        self._scale, self._slope = HeightScaleBatch(k), SlopeFitBatch(self.p.b_c_m)
        self._imu = np.zeros((2, k, IMU_ROWS))  # (phi, omega) x landings x control instants, newest last
        self._imu_rows = np.zeros(k, dtype=np.int64)
        self._abort_t0_s, self._aborted = np.full(k, np.nan), np.zeros(k, dtype=bool)
        self._y1_ref = np.full(k, np.nan)

    def _reset_law_where(self, starting: np.ndarray) -> None:
        super()._reset_law_where(starting)
        self._abort_t0_s, self._aborted = np.where(starting, np.nan, self._abort_t0_s), self._aborted & ~starting
        self._y1_ref = np.where(starting, np.nan, self._y1_ref)

    def reset_where(self, starting: np.ndarray, t0_s: np.ndarray, m: Any) -> None:
        """Start the landings ``starting`` on the priors."""
        p = self.p
        super().reset_where(starting, t0_s, _own(m, p.h_prior_m, np.radians(p.alpha_prior_deg)))
        self._scale.reset_where(starting, t0_s, 0.5 * (m.div_L + m.div_R))
        self._slope.reset_where(starting)
        self._imu_rows = np.where(starting, 0, self._imu_rows)

    def step(self, t_s: np.ndarray, m: Any) -> tuple[np.ndarray, np.ndarray]:
        return super().step(t_s, _own(m, *self._estimates(t_s)))

    def _descent_reference(self, x: SimpleNamespace, y1_per_s: np.ndarray) -> np.ndarray:
        """The setpoint within what the thrust can track at the estimated height, and no further below the
        estimated divergence than the vehicle can follow (:mod:`.indi_flow`); recorded during the descent."""
        p, h = self.p, x.h_m
        f = p.reference_thrust_fraction
        steady = -np.sqrt(f * np.maximum(p.u1_max_N / p.m_kg - p.g_mps2, 0.0) / h)
        lead = y1_per_s - f * p.g_mps2 / (p.k1_per_s * h)
        reference = np.where(p.setpoint_per_s < 0.0, np.maximum(np.maximum(p.setpoint_per_s, steady), lead),
                             p.setpoint_per_s)  # fmt: skip
        self._y1_ref = np.where(self._final, self._y1_ref, reference)  # (held at its last value after the descent)
        return reference

    def _sense(self, t_s: np.ndarray, m: Any) -> SimpleNamespace:
        """The ``indi-soft`` stage, then this step's frames into the estimates."""
        final, rolling = self._final, self._rolling  # (as they were when the frame arrived)
        x = super()._sense(t_s, m)
        imu = self._imu
        imu[:, :, :-1] = imu[:, :, 1:]
        imu[0, :, -1], imu[1, :, -1] = m.phi, m.omega
        self._imu_rows = np.minimum(self._imu_rows + 1, IMU_ROWS)
        new = m.new_frame
        if new.any():
            t_f = np.minimum(m.frame_time_s, t_s)
            self._scale.update_where(new, t_f, x.y1, self._estimator.model_velocity_change(t_f), ~final)
            sloping = new & ~rolling
            if sloping.any():
                phi_f, omega_f = self._imu_at(t_f, t_s, x.dt_s)
                self._slope.update_where(sloping, self._scale.h_m, x.y1, x.y2, phi_f, omega_f)
        return x

    def _imu_at(self, t_f: np.ndarray, t_s: np.ndarray, dt_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(phi, omega) of each control instant nearest ``t_f`` (the instants are a period apart)."""
        moving = dt_s > 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            back = np.where(moving, np.rint((t_s - t_f) / np.where(moving, dt_s, 1.0)), 0.0).astype(np.int64)
        column = IMU_ROWS - 1 - np.minimum(back, self._imu_rows - 1)
        landings = np.arange(self.k)
        return self._imu[0, landings, column], self._imu[1, landings, column]

    def _advance_phase(self, t_s: np.ndarray, m: Any, x: SimpleNamespace) -> None:
        """Abort when the slope is confidently beyond the envelope (only above the final phase), else the
        ``indi-soft`` phases; after an abort, none."""
        aborting = ~self._aborted & ~self._final & self._beyond_envelope()
        if aborting.any():
            self._abort_t0_s = np.where(aborting, t_s, self._abort_t0_s)
            self._aborted = self._aborted | aborting
        super()._advance_phase(t_s, m, x)

    def _may_enter_final(self) -> np.ndarray:
        return ~self._aborted

    def _beyond_envelope(self) -> np.ndarray:
        """|tan(alpha_est)| - k sigma_tan > tan(max_slope_deg), from ``abort_min_frames`` frames on (NaN: no)."""
        p, slope = self.p, self._slope
        lower_tan = np.abs(slope.tan_alpha) - p.abort_sigmas * slope.sigma_tan
        return (slope.instants >= p.abort_min_frames) & (lower_tan > np.tan(np.radians(p.max_slope_deg)))

    def _increments(self, x: SimpleNamespace) -> tuple[Any, Any, Any, Any, tuple[np.ndarray, ...]]:
        base1, du1, base2, du2, values = super()._increments(x)
        h, sigma_h = self._scale.predicted(x.t_s)
        estimates = (h, sigma_h, self._slope.alpha_rad, self._slope.sigma_rad)
        aborted = self._aborted
        if aborted.any():  # the climb then the hover on the final phase's vertical-speed law, the roll held level
            p, m = self.p, x.m
            v_ref = np.where(x.t_s - self._abort_t0_s < p.abort_climb_s, p.abort_climb_mps, 0.0)
            held = attitude_hold_Nm(m.phi, m.omega, p.attitude_hold_kp_per_s2, p.attitude_hold_kd_per_s, p.Ixx_kgm2)
            du1 = np.where(aborted, self._vertical_speed_increment(v_ref, p.k_vz_per_s, m.phi), du1)
            du2 = np.where(aborted, held, du2)
            values = (*values[:_PHI_CMD], np.where(aborted, 0.0, values[_PHI_CMD]),
                      np.where(aborted, v_ref, values[_PHI_CMD + 1]), *values[_PHI_CMD + 2 :])  # fmt: skip
        return base1, du1, base2, du2, (*values, *(np.where(np.isfinite(v), v, np.nan) for v in estimates),
                                        aborted.astype(np.float64), self._y1_ref)  # fmt: skip

    def _estimates(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(height [m], slope [rad]) to fly on at ``t_s``: the estimates once identified (the height carried on
        from the last frame at its divergence), else the priors."""
        p, scale, slope = self.p, self._scale, self._slope
        h, sigma_h = scale.predicted(t_s)
        known = np.isfinite(h) & (sigma_h < p.h_identified_rel * h)
        h = np.where(known, h, p.h_prior_m * scale.shape(t_s))
        identified = np.isfinite(slope.alpha_rad) & (slope.sigma_rad < np.radians(p.alpha_identified_deg))
        return h, np.where(identified, slope.alpha_rad, np.radians(p.alpha_prior_deg))


def _own(m: Any, h_m: np.ndarray, alpha_rad: np.ndarray) -> SimpleNamespace:
    """The measurements ``m`` with the oracle inputs replaced (the other fields the same arrays)."""
    own = SimpleNamespace(**{name: getattr(m, name) for name in _MEASURED})
    own.h, own.alpha = h_m, alpha_rad
    return own
