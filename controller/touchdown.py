"""Touchdown strategy of Section 3.3: latched roll engagement, guarded drift engagement, thrust allocation.

Shared by INDI and PID so both engage and compensate drift by the same rule.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class Engagement:
    """Roll engages (and latches) once |y2| > epsilon_y; drift runs with roll while |sin(phi)| >= s_min.

    `eq:delta_in3` divides by sin(phi), which is 0 at the instant roll engages over a level attitude; the
    guard ``min_abs_sin_phi`` keeps the drift increment's 1/sin(phi) amplification bounded. One landing (floats,
    ``xp`` = :mod:`math`) or many (arrays over the landings, ``xp`` = :mod:`numpy`; the flags are then bool arrays).
    """

    def __init__(self, epsilon_y_per_s: Any, drift_enabled: bool, min_abs_sin_phi: Any, xp: Any = math) -> None:
        self._epsilon_y = epsilon_y_per_s
        self._drift_enabled = drift_enabled
        self._min_abs_sin_phi = min_abs_sin_phi
        self._xp = xp
        self.reset()

    def reset(self, like: Any = None) -> None:
        """Disengage both (start of a landing); ``like``: an array over the landings, whose shape the flags take."""
        self.roll = self.drift = False if like is None else np.zeros(np.shape(like), dtype=bool)

    def reset_where(self, starting: np.ndarray) -> None:
        """Disengage both for the landings ``starting`` (arrays over the landings); the others keep theirs."""
        self.roll, self.drift = self.roll & ~starting, self.drift & ~starting

    def update(self, y2: Any, phi_rad: Any) -> None:
        """Update the flags from this step's y2 [1/s] and roll angle [rad]."""
        self.roll = self.roll | (abs(y2) > self._epsilon_y)
        if self._drift_enabled:
            self.drift = self.roll & (abs(self._xp.sin(phi_rad)) >= self._min_abs_sin_phi)


def allocate_thrust(
    mode: str, du1_N: float, g1: float, e3: float, g3: float, drift_weight: float
) -> tuple[float, float]:
    """Total thrust increment and the drift objective's share of it, (du1 + du1_drift, du1_drift) [N].

    ``du1_N`` serves the divergence objective (its ydot error is g1*du1); e3 = nu3 - y3_dot is the drift
    objective's ydot error, whose effectiveness is g3 (`eq:y3`). Call only while drift is engaged.

    - ``paper``: du1' = e3/g3 added to du1 (`eq:delta_in3`, `eq:control_input3`); the two objectives
      compete on one actuator and the drift one is weighted by 1/sin(phi)^2 relative to the divergence one.
    - ``wls``: minimise (g1 du - g1 du1)^2 + w (g3 du - e3)^2 over du, i.e.
      du = (g1^2 du1 + w g3 e3)/(g1^2 + w g3^2); no division by sin(phi).
    """
    if mode == "paper":
        du1_drift = e3 / g3
    else:
        du_total = (g1 * g1 * du1_N + drift_weight * g3 * e3) / (g1 * g1 + drift_weight * g3 * g3)
        du1_drift = du_total - du1_N
    return du1_N + du1_drift, du1_drift


def attitude_hold_Nm(phi_rad: float, omega_rad_s: float, kp_per_s2: float, kd_per_s: float, Ixx_kgm2: float) -> float:
    """Roll moment holding phi = 0 from the IMU before engagement: u2 = -Ixx (kp phi + kd omega) [N.m]."""
    return -Ixx_kgm2 * (kp_per_s2 * phi_rad + kd_per_s * omega_rad_s)


def clamp(value: float, low: float, high: float) -> float:
    """value limited to [low, high]."""
    return low if value < low else high if value > high else value
