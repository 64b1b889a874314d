"""Velocity estimation from late, slow camera frames: one small Kalman filter per axis, fused at the frame's stamp.

The cameras give the local divergences and the ventral flow at 30 Hz, each frame captured ``frame_time_s``
(earlier than the control instant by the camera delay). Scaled by the height source they are metric velocities
(`eq:observation`, `eq:observation2`, exact camera heights of `eq:height`):

    h_R,L = h +- b_c sin(phi - alpha)/cos(alpha),   hdot = (theta_R h_R + theta_L h_L)/2,   Ydot = theta_y h

(the roll-rate terms b_c omega cos(phi - alpha)/cos(alpha) cancel in the sum). Between frames each axis follows
the controller's model driven by the modelled thrust and the IMU roll (`eq:dynamics`, on h = Z - Y tan(alpha)):

    hddot = (u1/m) cos(phi - alpha)/cos(alpha) - g + b_h,   Yddot = -(u1/m) sin(phi) + b_Y

with b an acceleration bias (model error: mass, thrust) estimated as a random walk. The filter's state (v, b)
lives at the time of the last fused frame; a new frame is fused at its own stamp after propagating over the
recorded model history, and the estimate of the control instant is predicted forward over the same history.
The height source is only a scale here: it is never differentiated.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from .base import Measurements

HISTORY_ROWS = 50
"""Control instants the model history keeps: 0.5 s at the 100 Hz default rate, beyond the longest frame delay
(capture to arrival) the estimator looks back; older look-ups clamp to the oldest instant."""


class ModelHistory:
    """Recent control instants: height source, IMU roll and the cumulative model velocity change per axis.

    ``push`` at each control instant t_k adds a_k (t_k - t_{k-1}) to each cumulative integral A, where a_k is the
    model acceleration over the period ending at t_k; A is piecewise linear in t, so interpolation is exact.
    """

    def __init__(self, length: int) -> None:
        self._rows: deque[tuple[float, float, float, float, float]] = deque(maxlen=length)

    def reset(self, t_s: float, h_m: float, phi_rad: float) -> None:
        """Start with one instant, integrals 0."""
        self._rows.clear()
        self._rows.append((t_s, h_m, phi_rad, 0.0, 0.0))

    def push(self, t_s: float, h_m: float, phi_rad: float, a_h_mps2: float, a_y_mps2: float) -> None:
        """Record instant t_s; the accelerations act over the period since the previous instant."""
        t0, _, _, A_h, A_y = self._rows[-1]
        dt = t_s - t0
        self._rows.append((t_s, h_m, phi_rad, A_h + a_h_mps2 * dt, A_y + a_y_mps2 * dt))

    def latest(self) -> tuple[float, float, float, float, float]:
        """(t, h, phi, A_h, A_y) of the newest instant."""
        return self._rows[-1]

    def at(self, t_s: float) -> tuple[float, float, float, float]:
        """(h, phi, A_h, A_y) interpolated at t_s (clamped to the recorded span)."""
        rows = self._rows
        if t_s >= rows[-1][0]:
            return rows[-1][1:]
        for i in range(len(rows) - 1, 0, -1):
            lo = rows[i - 1]
            if lo[0] <= t_s:
                hi = rows[i]
                w = (t_s - lo[0]) / (hi[0] - lo[0]) if hi[0] > lo[0] else 1.0
                return tuple(a + w * (b - a) for a, b in zip(lo[1:], hi[1:], strict=True))  # type: ignore[return-value]
        return rows[0][1:]


def frame_velocities(m: Any, h_m: Any, phi_rad: Any, *, b_c_m: Any, div_noise_per_s: Any, flow_noise_prop: Any,
                     ventral_noise_per_s: Any, xp: Any = math) -> tuple[Any, Any, Any, Any]:  # fmt: skip
    """(hdot, Ydot, r_h, r_y): a frame's metric velocities at height h_m and roll phi (`eq:observation`,
    `eq:observation2`, the exact camera heights of `eq:height`) and their variances under the assumed noise. One
    landing (floats, ``xp`` = :mod:`math`) or many (arrays over the landings, ``xp`` = :mod:`numpy`)."""
    d = b_c_m * xp.sin(phi_rad - m.alpha) / xp.cos(m.alpha)
    h_R, h_L = h_m + d, h_m - d
    hd_R, hd_L = m.div_R * h_R, m.div_L * h_L
    sd2, p2 = div_noise_per_s * div_noise_per_s, flow_noise_prop * flow_noise_prop
    v_h = 0.5 * (hd_R + hd_L)
    v_y = m.ventral_flow * h_m
    r_h = 0.25 * (sd2 * (h_R * h_R + h_L * h_L) + p2 * (hd_R * hd_R + hd_L * hd_L)) + 1e-6
    r_y = (ventral_noise_per_s * h_m) ** 2 + p2 * v_y * v_y + 1e-6
    return v_h, v_y, r_h, r_y


class LateFrameKalman:
    """Kalman filter on (v, b) = (velocity [m/s], acceleration bias [m/s^2]) of one axis, at the last frame time.

    Propagation over dt with the model's velocity change dA: v += dA + b dt, P = F P F' + Q with F = [[1, dt],
    [0, 1]] and Q from white acceleration noise (``accel_psd``, m^2/s^3) and a random-walk bias (``bias_psd``,
    m^2/s^5). Measurement z = v + noise (variance r).
    """

    def __init__(self, accel_psd: float, bias_psd: float) -> None:
        self._qa = accel_psd
        self._qb = bias_psd
        self.reset(0.0, 0.0, 0.0, 1.0, 1.0)

    def reset(self, t_s: float, v_mps: float, A_mps: float, var_v: float, var_b: float) -> None:
        """State v at t_s (A the history's cumulative model integral there), bias 0."""
        self.t_s, self.A_mps = t_s, A_mps
        self.v_mps, self.b_mps2 = v_mps, 0.0
        self._p = [var_v, 0.0, var_b]  # P00, P01 = P10, P11

    def fuse(self, t_s: float, A_mps: float, z_mps: float, r: float) -> None:
        """Propagate to the frame time t_s (cumulative model integral A_mps there) and fuse measurement z."""
        dt = t_s - self.t_s
        if dt < 0.0:
            return  # older than the state: already superseded
        p00, p01, p11 = self._p
        qa, qb = self._qa, self._qb
        self.v_mps += (A_mps - self.A_mps) + self.b_mps2 * dt
        p00 = p00 + 2.0 * dt * p01 + dt * dt * p11 + qa * dt + qb * dt**3 / 3.0
        p01 = p01 + dt * p11 + qb * dt * dt / 2.0
        p11 = p11 + qb * dt
        s = p00 + r
        k0, k1 = p00 / s, p01 / s
        innovation = z_mps - self.v_mps
        self.v_mps += k0 * innovation
        self.b_mps2 += k1 * innovation
        self._p = [(1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01]
        self.t_s, self.A_mps = t_s, A_mps

    def predict(self, t_s: float, A_mps: float) -> float:
        """Velocity at t_s (after the state time) from the model's cumulative integral A_mps there."""
        return self.v_mps + (A_mps - self.A_mps) + self.b_mps2 * (t_s - self.t_s)


class FlowEstimator:
    """Vertical (h) and lateral (Y) velocity, acceleration and lateral position at the control instant.

    After :meth:`update`: ``v_h_mps``, ``v_y_mps``, ``v_z_mps`` = v_h + v_y tan(alpha) (world vertical),
    ``a_h_mps2``, ``a_y_mps2``, ``a_z_mps2`` (model acceleration under the current modelled thrust plus bias) and
    ``y_m`` (lateral displacement since reset, the integral of v_y).
    """

    def __init__(
        self,
        m_kg: float,
        g_mps2: float,
        b_c_m: float,
        *,
        div_noise_per_s: float,
        flow_noise_prop: float,
        ventral_noise_per_s: float,
        accel_psd: float,
        bias_psd: float,
    ) -> None:
        self._m, self._g, self._b_c = m_kg, g_mps2, b_c_m
        self._sd, self._prop, self._sv = div_noise_per_s, flow_noise_prop, ventral_noise_per_s
        self._kf_h = LateFrameKalman(accel_psd, bias_psd)
        self._kf_y = LateFrameKalman(accel_psd, bias_psd)
        self._history = ModelHistory(HISTORY_ROWS)
        self._clear()

    def _clear(self) -> None:
        self.v_h_mps = self.v_y_mps = self.v_z_mps = 0.0
        self.a_h_mps2 = self.a_y_mps2 = self.a_z_mps2 = 0.0
        self.y_m = 0.0
        self._t_s = 0.0
        self._phi_rad = 0.0

    def model_accel(self, u1_N: float, phi_rad: float, alpha_rad: float) -> tuple[float, float]:
        """(hddot, Yddot) of the model without bias [m/s^2] (`eq:dynamics` on h = Z - Y tan(alpha))."""
        f = u1_N / self._m
        return f * math.cos(phi_rad - alpha_rad) / math.cos(alpha_rad) - self._g, -f * math.sin(phi_rad)

    def measured_velocities(self, m: Measurements, h_m: float, phi_rad: float) -> tuple[float, float, float, float]:
        """(hdot, Ydot, r_h, r_y): the frame's metric velocities at height h_m and roll phi, and their variances."""
        return frame_velocities(m, h_m, phi_rad, b_c_m=self._b_c, div_noise_per_s=self._sd,
                                flow_noise_prop=self._prop, ventral_noise_per_s=self._sv)  # fmt: skip

    def reset(self, t_s: float, m: Measurements) -> None:
        """Start at t_s from the first frame (bias 0)."""
        self._clear()
        self._t_s, self._phi_rad = t_s, m.phi
        self._history.reset(t_s, m.h, m.phi)
        v_h, v_y, r_h, r_y = self.measured_velocities(m, m.h, m.phi)
        self._kf_h.reset(t_s, v_h, 0.0, r_h + 0.01, 1.0)
        self._kf_y.reset(t_s, v_y, 0.0, r_y + 0.01, 1.0)
        self._finish(t_s, m.alpha, 0.0, 0.0, 0.0, 0.0)

    def update(self, t_s: float, m: Measurements, u1_N: float) -> None:
        """Advance to control instant t_s: record the model, fuse a new frame at its stamp, predict to t_s.

        ``u1_N`` is the modelled thrust over the period ending at t_s (the actuator model's output).
        """
        dt = t_s - self._t_s
        history = self._history
        if dt > 0.0:
            a_h, a_y = self.model_accel(u1_N, 0.5 * (self._phi_rad + m.phi), m.alpha)
            history.push(t_s, m.h, m.phi, a_h, a_y)
        if m.new_frame:
            t_f = min(m.frame_time_s, t_s)
            h_f, phi_f, A_h, A_y = history.at(t_f)
            v_h, v_y, r_h, r_y = self.measured_velocities(m, h_f, phi_f)
            self._kf_h.fuse(t_f, A_h, v_h, r_h)
            self._kf_y.fuse(t_f, A_y, v_y, r_y)
        _, _, _, A_h_now, A_y_now = history.latest()
        v_y_prev = self.v_y_mps
        a_h_now, a_y_now = self.model_accel(u1_N, m.phi, m.alpha)
        self._finish(t_s, m.alpha, A_h_now, A_y_now, a_h_now, a_y_now)
        if dt > 0.0:
            self.y_m += 0.5 * (v_y_prev + self.v_y_mps) * dt  # lateral displacement: trapezoid of the estimate
        self._t_s, self._phi_rad = t_s, m.phi

    def _finish(self, t_s: float, alpha_rad: float, A_h: float, A_y: float, a_h: float, a_y: float) -> None:
        """Estimates at the control instant t_s from the filters' states and the model's history."""
        kf_h, kf_y = self._kf_h, self._kf_y
        ta = math.tan(alpha_rad)
        self.v_h_mps = kf_h.predict(t_s, A_h)
        self.v_y_mps = kf_y.predict(t_s, A_y)
        self.a_h_mps2 = a_h + kf_h.b_mps2
        self.a_y_mps2 = a_y + kf_y.b_mps2
        self.v_z_mps = self.v_h_mps + ta * self.v_y_mps
        self.a_z_mps2 = self.a_h_mps2 + ta * self.a_y_mps2

    def model_velocity_change(self, t_s: float) -> float:
        """The model's vertical (h) velocity change from the reset to ``t_s`` [m/s], without bias (the recent
        history's; earlier instants clamp to its oldest)."""
        return self._history.at(t_s)[2]

    @property
    def bias_h_mps2(self) -> float:
        """Estimated vertical (h) acceleration bias [m/s^2]."""
        return self._kf_h.b_mps2
