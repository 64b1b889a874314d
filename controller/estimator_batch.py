"""The late-frame velocity estimator of :mod:`.estimator` over K landings flown in lockstep (``indi-soft`` batched).

The same filter, model and history per landing (the module docstring of :mod:`.estimator` gives the equations);
each landing fuses a frame at its own stamp when its own camera brings one (``new_frame`` per landing), and a
landing started afresh (:meth:`FlowEstimatorBatch.reset_where`) clears only its own state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .estimator import HISTORY_ROWS, frame_velocities

__all__ = ["FlowEstimatorBatch"]

_T, _H, _PHI, _A_H, _A_Y = range(5)


class _History:
    """:class:`~.estimator.ModelHistory` of K landings: rows (t, h, phi, A_h, A_y) x landings x instants, oldest
    first. A landing's reset fills all its instants with the first one, so a look-up before it clamps to it as
    the one-landing history (which holds only that instant then) does, and interpolation between two copies of
    it gives it back."""

    def __init__(self, k: int, length: int = HISTORY_ROWS) -> None:
        self.rows = np.zeros((5, k, length))

    def reset_where(self, starting: np.ndarray, t_s: np.ndarray, h_m: np.ndarray, phi_rad: np.ndarray) -> None:
        zeros = np.zeros_like(t_s)
        first = np.stack((t_s, h_m, phi_rad, zeros, zeros))[:, :, None]
        self.rows = np.where(starting[None, :, None], first, self.rows)

    def push_where(self, moving: np.ndarray, t_s: np.ndarray, h_m: np.ndarray, phi_rad: np.ndarray,
                   a_h_mps2: np.ndarray, a_y_mps2: np.ndarray) -> None:  # fmt: skip
        """Record instant t_s of the landings ``moving``; the accelerations act over the period since their
        previous instant."""
        rows = self.rows
        last = rows[:, :, -1]
        dt = t_s - last[_T]
        new = np.stack((t_s, h_m, phi_rad, last[_A_H] + a_h_mps2 * dt, last[_A_Y] + a_y_mps2 * dt))
        if moving.all():
            rows[:, :, :-1] = rows[:, :, 1:]
            rows[:, :, -1] = new
        elif moving.any():
            rows[:, moving, :-1] = rows[:, moving, 1:]
            rows[:, moving, -1] = new[:, moving]

    def latest(self) -> np.ndarray:
        """(t, h, phi, A_h, A_y) x landings of each newest instant."""
        return self.rows[:, :, -1]

    def at(self, t_s: np.ndarray) -> np.ndarray:
        """(h, phi, A_h, A_y) x landings interpolated at each t_s (clamped to the recorded span)."""
        rows = self.rows
        times = rows[_T]
        length = times.shape[1]
        count = (times <= t_s[:, None]).sum(axis=1)  # instants at or before t_s (the times never decrease)
        lo = np.maximum(count - 1, 0)
        hi = np.minimum(count, length - 1)
        landings = np.arange(times.shape[0])
        lo_rows, hi_rows = rows[1:, landings, lo], rows[1:, landings, hi]
        t_lo, t_hi = times[landings, lo], times[landings, hi]
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(t_hi > t_lo, (t_s - t_lo) / (t_hi - t_lo), 1.0)
        values = lo_rows + w * (hi_rows - lo_rows)
        values = np.where(count == length, rows[1:, :, -1], values)  # at or after the newest instant: it
        return np.where(count == 0, rows[1:, :, 0], values)  # before the oldest: the oldest


class _Kalman:
    """:class:`~.estimator.LateFrameKalman` of K landings: (v, b) and P = [[p00, p01], [p01, p11]] per landing."""

    def __init__(self, accel_psd: np.ndarray, bias_psd: np.ndarray) -> None:
        self._qa, self._qb = accel_psd, bias_psd  # (the controller's arrays: a landing put in a slot changes them)
        k = accel_psd.shape[0]
        self.t_s, self.A_mps, self.v_mps, self.b_mps2 = np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k)
        self._p00, self._p01, self._p11 = np.ones(k), np.zeros(k), np.ones(k)

    def reset_where(self, starting: np.ndarray, t_s: np.ndarray, v_mps: np.ndarray, var_v: np.ndarray) -> None:
        """State v at t_s for the landings ``starting`` (cumulative model integral 0 there), bias 0, its
        variance 1."""
        self.t_s, self.v_mps = np.where(starting, t_s, self.t_s), np.where(starting, v_mps, self.v_mps)
        self.A_mps, self.b_mps2 = np.where(starting, 0.0, self.A_mps), np.where(starting, 0.0, self.b_mps2)
        self._p00 = np.where(starting, var_v, self._p00)
        self._p01, self._p11 = np.where(starting, 0.0, self._p01), np.where(starting, 1.0, self._p11)

    def fuse_where(self, fusing: np.ndarray, t_s: np.ndarray, A_mps: np.ndarray, z_mps: np.ndarray,
                   r: np.ndarray) -> None:  # fmt: skip
        """Propagate the landings ``fusing`` to their frame times t_s and fuse their measurements z (a frame older
        than a landing's state is skipped: already superseded)."""
        dt = t_s - self.t_s
        fusing = fusing & (dt >= 0.0)
        qa, qb = self._qa, self._qb
        v = self.v_mps + (A_mps - self.A_mps) + self.b_mps2 * dt
        p00 = self._p00 + 2.0 * dt * self._p01 + dt * dt * self._p11 + qa * dt + qb * dt**3 / 3.0
        p01 = self._p01 + dt * self._p11 + qb * dt * dt / 2.0
        p11 = self._p11 + qb * dt
        s = p00 + r
        k0, k1 = p00 / s, p01 / s
        innovation = z_mps - v
        self.v_mps = np.where(fusing, v + k0 * innovation, self.v_mps)
        self.b_mps2 = np.where(fusing, self.b_mps2 + k1 * innovation, self.b_mps2)
        self._p00 = np.where(fusing, (1.0 - k0) * p00, self._p00)
        self._p01 = np.where(fusing, (1.0 - k0) * p01, self._p01)
        self._p11 = np.where(fusing, p11 - k1 * p01, self._p11)
        self.t_s, self.A_mps = np.where(fusing, t_s, self.t_s), np.where(fusing, A_mps, self.A_mps)

    def predict(self, t_s: np.ndarray, A_mps: np.ndarray) -> np.ndarray:
        """Velocity at t_s from the model's cumulative integral A_mps there."""
        return self.v_mps + (A_mps - self.A_mps) + self.b_mps2 * (t_s - self.t_s)


class FlowEstimatorBatch:
    """:class:`~.estimator.FlowEstimator` over K landings: the same estimates (``v_h_mps``, ``v_y_mps``,
    ``v_z_mps``, ``a_h_mps2``, ``a_y_mps2``, ``a_z_mps2``, ``y_m``, :attr:`bias_h_mps2`) as arrays.

    ``p``: the controller's settings as arrays over the landings (``m_kg``, ``g_mps2``, ``b_c_m`` and the
    estimator's noise settings), read as they are at each step.
    """

    def __init__(self, p: Any) -> None:
        self._p = p
        k = p.m_kg.shape[0]
        self._kf_h = _Kalman(p.accel_psd_m2ps3, p.bias_psd_m2ps5)
        self._kf_y = _Kalman(p.accel_psd_m2ps3, p.bias_psd_m2ps5)
        self._history = _History(k)
        zeros = np.zeros(k)
        self.v_h_mps = self.v_y_mps = self.v_z_mps = zeros
        self.a_h_mps2 = self.a_y_mps2 = self.a_z_mps2 = zeros
        self.y_m = self._t_s = self._phi_rad = zeros

    def model_accel(self, u1_N: np.ndarray, phi_rad: np.ndarray, alpha_rad: np.ndarray) -> tuple[np.ndarray, ...]:
        """(hddot, Yddot) of the model without bias [m/s^2] (`eq:dynamics` on h = Z - Y tan(alpha))."""
        f = u1_N / self._p.m_kg
        return f * np.cos(phi_rad - alpha_rad) / np.cos(alpha_rad) - self._p.g_mps2, -f * np.sin(phi_rad)

    def measured_velocities(self, m: Any, h_m: np.ndarray, phi_rad: np.ndarray) -> tuple[np.ndarray, ...]:
        """(hdot, Ydot, r_h, r_y): each frame's metric velocities at height h_m and roll phi, and their variances."""
        p = self._p
        return frame_velocities(m, h_m, phi_rad, b_c_m=p.b_c_m, div_noise_per_s=p.div_noise_per_s,
                                flow_noise_prop=p.flow_noise_prop, ventral_noise_per_s=p.ventral_noise_per_s,
                                xp=np)  # fmt: skip

    def reset_where(self, starting: np.ndarray, t_s: np.ndarray, m: Any) -> None:
        """Start the landings ``starting`` at t_s from their first frame (bias 0); the others go on."""
        self._t_s, self._phi_rad = np.where(starting, t_s, self._t_s), np.where(starting, m.phi, self._phi_rad)
        self.y_m = np.where(starting, 0.0, self.y_m)
        self._history.reset_where(starting, t_s, m.h, m.phi)
        v_h, v_y, r_h, r_y = self.measured_velocities(m, m.h, m.phi)
        self._kf_h.reset_where(starting, t_s, v_h, r_h + 0.01)
        self._kf_y.reset_where(starting, t_s, v_y, r_y + 0.01)
        zeros = np.zeros_like(t_s)
        self._finish(t_s, m.alpha, zeros, zeros, zeros, zeros, only=starting)

    def update(self, t_s: np.ndarray, m: Any, u1_N: np.ndarray) -> None:
        """Advance every landing to its control instant t_s: record the model, fuse its new frame at its stamp,
        predict to t_s (``u1_N``: the modelled thrust over the period ending at t_s)."""
        dt = t_s - self._t_s
        moving = dt > 0.0
        history = self._history
        if moving.any():
            a_h, a_y = self.model_accel(u1_N, 0.5 * (self._phi_rad + m.phi), m.alpha)
            history.push_where(moving, t_s, m.h, m.phi, a_h, a_y)
        if m.new_frame.any():
            t_f = np.minimum(m.frame_time_s, t_s)
            h_f, phi_f, A_h, A_y = history.at(t_f)
            v_h, v_y, r_h, r_y = self.measured_velocities(m, h_f, phi_f)
            self._kf_h.fuse_where(m.new_frame, t_f, A_h, v_h, r_h)
            self._kf_y.fuse_where(m.new_frame, t_f, A_y, v_y, r_y)
        latest = history.latest()
        v_y_prev = self.v_y_mps
        a_h_now, a_y_now = self.model_accel(u1_N, m.phi, m.alpha)
        self._finish(t_s, m.alpha, latest[_A_H], latest[_A_Y], a_h_now, a_y_now, only=None)
        self.y_m = np.where(moving, self.y_m + 0.5 * (v_y_prev + self.v_y_mps) * dt, self.y_m)
        self._t_s, self._phi_rad = t_s, m.phi

    def _finish(self, t_s: np.ndarray, alpha_rad: np.ndarray, A_h: np.ndarray, A_y: np.ndarray, a_h: np.ndarray,
                a_y: np.ndarray, *, only: np.ndarray | None) -> None:  # fmt: skip
        """Estimates at the control instants t_s from the filters' states and the model's history (``only``: of
        those landings; the others keep theirs)."""
        kf_h, kf_y = self._kf_h, self._kf_y
        ta = np.tan(alpha_rad)
        v_h, v_y = kf_h.predict(t_s, A_h), kf_y.predict(t_s, A_y)
        a_h, a_y = a_h + kf_h.b_mps2, a_y + kf_y.b_mps2
        values = (v_h, v_y, a_h, a_y, v_h + ta * v_y, a_h + ta * a_y)
        if only is not None:
            old = (self.v_h_mps, self.v_y_mps, self.a_h_mps2, self.a_y_mps2, self.v_z_mps, self.a_z_mps2)
            values = tuple(np.where(only, new, was) for new, was in zip(values, old, strict=True))
        self.v_h_mps, self.v_y_mps, self.a_h_mps2, self.a_y_mps2, self.v_z_mps, self.a_z_mps2 = values

    def model_velocity_change(self, t_s: np.ndarray) -> np.ndarray:
        """Each model's vertical (h) velocity change from its reset to ``t_s`` [m/s], without bias (the recent
        history's; earlier instants clamp to its oldest)."""
        return self._history.at(t_s)[_A_H - 1]

    @property
    def bias_h_mps2(self) -> np.ndarray:
        """Estimated vertical (h) acceleration bias [m/s^2] of each landing."""
        return self._kf_h.b_mps2
