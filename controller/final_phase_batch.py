"""The touchdown manoeuvre of :mod:`.final_phase` over K landings flown in lockstep (``indi-soft`` batched).

The plan itself is solved per landing by :func:`~.final_phase.plan_touchdown` (an iteration, once when a landing
starts and once when its final phase starts) and kept here as arrays over the landings (:class:`Plans`); what the
controller evaluates every step (the bang-bang roll profile, the lateral reference of the build, the terminal
descent speed) is here on those arrays: the formulas of :class:`~.final_phase.RollProfile`,
:meth:`~.final_phase.TouchdownPlan.lateral_reference` and :func:`~.final_phase.terminal_descent_speed` with
each branch a mask. The one-landing controller keeps the scalar forms (numpy on one value costs about ten times
more per operation); tests/test_lockstep_controller.py holds the two to the same numbers.
"""

from __future__ import annotations

import numpy as np

from .final_phase import TouchdownPlan

__all__ = ["Plans", "Rolls", "lateral_reference", "terminal_descent_speed"]


class Rolls:
    """Rest-to-rest bang-bang rotations from ``phi0`` to ``phi1`` [rad] at ``accel`` [rad/s^2], one per landing
    (:class:`~.final_phase.RollProfile` each); the signed acceleration and the duration kept from each start."""

    def __init__(self, k: int) -> None:
        self.phi0_rad, self.phi1_rad = np.zeros(k), np.zeros(k)
        self.signed_accel_rad_s2, self.duration_s = np.zeros(k), np.zeros(k)

    def start_where(self, starting: np.ndarray, phi0_rad: np.ndarray, phi1_rad: np.ndarray, accel: np.ndarray) -> None:
        """The landings ``starting`` begin a rotation from ``phi0_rad`` to ``phi1_rad``; duration 2 sqrt(|phi1 -
        phi0|/a)."""
        self.phi0_rad = np.where(starting, phi0_rad, self.phi0_rad)
        self.phi1_rad = np.where(starting, phi1_rad, self.phi1_rad)
        delta = phi1_rad - phi0_rad
        self.signed_accel_rad_s2 = np.where(starting, np.copysign(accel, delta), self.signed_accel_rad_s2)
        self.duration_s = np.where(starting, 2.0 * np.sqrt(np.abs(delta) / accel), self.duration_s)

    def angle_rad(self, tau_s: np.ndarray) -> np.ndarray:
        """phi [rad] at tau_s after each start (the first of :meth:`at`); tau_s may carry a leading axis of
        instants (the integrals' nodes)."""
        phi0, phi1, a, T = self.phi0_rad, self.phi1_rad, self.signed_accel_rad_s2, self.duration_s
        rest = T - tau_s
        moving = np.where(tau_s <= 0.5 * T, phi0 + 0.5 * a * tau_s * tau_s, phi1 - 0.5 * a * rest * rest)
        return np.where(tau_s < 0.0, phi0, np.where(tau_s >= T, phi1, moving))

    def at(self, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi [rad], omega [rad/s], angular acceleration [rad/s^2]) at tau_s after each start."""
        a, T = self.signed_accel_rad_s2, self.duration_s
        first = tau_s <= 0.5 * T
        still = (tau_s < 0.0) | (tau_s >= T)
        omega = np.where(still, 0.0, np.where(first, a * tau_s, a * (T - tau_s)))
        accel = np.where(still, 0.0, np.where(first, a, -a))
        return self.angle_rad(tau_s), omega, accel


class Plans:
    """Each landing's :class:`~.final_phase.TouchdownPlan` as arrays (the fields the steps read)."""

    def __init__(self, k: int) -> None:
        self.alpha_rad, self.build_s, self.build_accel_mps2 = np.zeros(k), np.ones(k), np.zeros(k)
        self.y_start_m, self.z_start_m, self.hold_s = np.zeros(k), np.zeros(k), np.zeros(k)

    def put(self, i: int, plan: TouchdownPlan) -> None:
        """Landing ``i`` flies ``plan`` from now on."""
        self.alpha_rad[i], self.build_s[i], self.build_accel_mps2[i] = plan.alpha_rad, plan.build_s, \
            plan.build_accel_mps2  # fmt: skip
        self.y_start_m[i], self.z_start_m[i], self.hold_s[i] = plan.y_start_m, plan.z_start_m, plan.hold_s


def lateral_reference(plans: Plans, t_go_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Y_ref [m], v_ref [m/s], a_ref [m/s^2]) t_go_s before each roll start: rest, then the build ramp."""
    a, T = plans.build_accel_mps2, plans.build_s
    y_rest = plans.y_start_m - 0.5 * a * T * T
    resting = t_go_s >= T
    tau = T - np.maximum(t_go_s, 0.0)
    return (np.where(resting, y_rest, y_rest + 0.5 * a * tau * tau), np.where(resting, 0.0, a * tau),
            np.where(resting, 0.0, a))  # fmt: skip


def _rest_of_roll(
    rolls: Rolls, t0_s: np.ndarray, n: int, g_mps2: np.ndarray, v0_mps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Trapezoid integral of Yddot = -g tan(phi_ref) from t0_s to each roll's end in n intervals: (v_end, dY);
    the nodes of all landings at once, the sums in the one-landing loop's order."""
    dt = np.maximum(rolls.duration_s - t0_s, 0.0) / n
    nodes = t0_s + np.arange(n + 1)[:, None] * dt  # (n + 1) x landings
    a = -g_mps2 * np.tan(rolls.angle_rad(nodes))
    v = np.cumsum(np.concatenate((v0_mps[None], 0.5 * (a[:-1] + a[1:]) * dt)), axis=0)
    y = np.cumsum(0.5 * (v[:-1] + v[1:]) * dt, axis=0)
    return v[-1], y[-1]


def terminal_descent_speed(
    rolls: Rolls,
    tau_s: np.ndarray,
    v_y_mps: np.ndarray,
    *,
    g_mps2: np.ndarray,
    height_to_go_m: np.ndarray,
    hold_s: np.ndarray,
    t_min_s: np.ndarray,
) -> np.ndarray:
    """World vertical descent speed [m/s] that brings the feet down when the lateral speed reaches 0, per landing
    (:func:`~.final_phase.terminal_descent_speed`, whose docstring gives the derivation)."""
    T_r = rolls.duration_s
    ta = np.tan(rolls.phi1_rad)
    t = np.maximum(tau_s, 0.0)
    v, y = _rest_of_roll(rolls, t, 16, g_mps2, v_y_mps)
    t_rest = np.maximum(T_r - t, 0.0)
    push = g_mps2 * ta
    hold_left = np.maximum(hold_s - np.maximum(t - T_r, 0.0), 0.0)
    level = np.abs(push) <= 1e-9
    t_h = np.where(level, hold_left, v / np.where(level, 1.0, push))
    t_h = np.minimum(np.maximum(t_h, 0.0), hold_s + 0.3)
    y = y + v * t_h - 0.5 * push * t_h * t_h
    t_star = np.maximum(t_rest + t_h, t_min_s)
    return (height_to_go_m - ta * y) / t_star
