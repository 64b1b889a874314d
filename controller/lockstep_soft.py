"""``indi-soft`` over K landings flown in lockstep (:class:`~.indi_soft.IndiSoftController` on arrays, issue 22).

The same stages in the same order as the one-landing controller (its module docstring gives the law): the
shared frame of :class:`~.lockstep.LockstepController`, then estimation (:mod:`.estimator_batch`), the phase
logic (final phase from ``final_height_m`` down, the roll start when the predicted t_go reaches 0), the thrust
law of the landing's phase and the attitude or roll-manoeuvre moment (:mod:`.final_phase_batch`). What a branch
per landing decides there is a mask here; each landing's touchdown plan is solved by the same scalar solver
(:func:`~.final_phase.plan_touchdown`) when the landing starts and when its final phase starts.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np

from .config import IndiSoftConfig
from .estimator_batch import FlowEstimatorBatch
from .final_phase import planned_touchdown
from .final_phase_batch import Plans, Rolls, lateral_reference, terminal_descent_speed
from .indi import indi_increment
from .indi_soft import IndiSoftController
from .lockstep import LockstepController
from .touchdown import attitude_hold_Nm

__all__ = ["LockstepIndiSoft"]


class LockstepIndiSoft(LockstepController):
    """:class:`~.indi_soft.IndiSoftController` over K landings."""

    config_type: ClassVar[type[IndiSoftConfig]] = IndiSoftConfig
    law_signals: ClassVar[tuple[str, ...]] = IndiSoftController.law_signals
    event_names: ClassVar[tuple[str, ...]] = IndiSoftController.event_names

    def _configure_law(self) -> None:
        k = self.k
        self._estimator = FlowEstimatorBatch(self.p)
        self._plans, self._rolls = Plans(k), Rolls(k)
        self._final, self._rolling = np.zeros(k, dtype=bool), np.zeros(k, dtype=bool)
        self._roll_t0_s, self._t_go_s, self._v_ref_mps = np.zeros(k), np.full(k, np.inf), np.zeros(k)
        self._tune_law()

    def _tune_law(self) -> None:
        p = self.p
        self._roll_accel_rad_s2 = p.roll_torque_fraction * p.u2_max_Nm / p.Ixx_kgm2
        self._tilt_max_rad = np.radians(p.tilt_max_deg)
        self._attitude_lag_s = p.attitude_hold_kd_per_s / p.attitude_hold_kp_per_s2

    def _reset_law_where(self, starting: np.ndarray) -> None:
        self._final, self._rolling = self._final & ~starting, self._rolling & ~starting
        self._roll_t0_s = np.where(starting, 0.0, self._roll_t0_s)
        self._t_go_s = np.where(starting, np.inf, self._t_go_s)
        self._v_ref_mps = np.where(starting, 0.0, self._v_ref_mps)

    def reset_where(self, starting: np.ndarray, t0_s: np.ndarray, m: Any) -> None:
        """The shared frame's reset, the estimator from each first frame, each landing's plan for its slope."""
        super().reset_where(starting, t0_s, m)
        self._estimator.reset_where(starting, t0_s, m)
        self._make_plans(starting, m.alpha)

    def _make_plans(self, which: np.ndarray, alpha_rad: np.ndarray) -> None:
        p = self.p
        for i in np.flatnonzero(which):
            self._plans.put(i, planned_touchdown(
                float(alpha_rad[i]), speed_mps=float(p.final_speed_mps[i]), g_mps2=float(p.g_mps2[i]),
                roll_accel_rad_s2=float(self._roll_accel_rad_s2[i]), build_s=float(p.build_time_s[i]),
                hold_s=float(p.hold_time_s[i]), h_contact_m=float(p.h_contact_m[i]), b_c_m=float(p.b_c_m[i]),
                clearance_m=float(p.clearance_m[i])))  # fmt: skip

    def _sense(self, t_s: np.ndarray, m: Any) -> SimpleNamespace:
        """The shared stage, then estimation and the phase logic; roll engagement is the manoeuvre's start."""
        x = super()._sense(t_s, m)
        self._estimator.update(t_s, m, x.a1_N)
        self._advance_phase(t_s, m, x)
        x.roll = self._rolling
        return x

    def _advance_phase(self, t_s: np.ndarray, m: Any, x: SimpleNamespace) -> None:
        """The final phase from ``final_height_m`` down, and the roll start when the predicted t_go reaches 0."""
        p = self.p
        entering = ~self._final & (m.h <= p.final_height_m) & self._may_enter_final()
        if entering.any():
            self._final = self._final | entering
            self._make_plans(entering, m.alpha)
        waiting = self._final & ~self._rolling
        if waiting.any():
            z_rel_m = m.h + self._estimator.y_m * np.tan(m.alpha)  # altitude above the terrain below the start
            self._t_go_s = np.where(waiting, (z_rel_m - self._plans.z_start_m) / p.final_speed_mps, self._t_go_s)
            starting = waiting & (self._t_go_s <= 0.5 * x.dt_s)  # the control instant nearest the roll start
            if starting.any():
                self._rolls.start_where(starting, m.phi, m.alpha, self._roll_accel_rad_s2)
                self._roll_t0_s = np.where(starting, t_s, self._roll_t0_s)
                self._rolling = self._rolling | starting

    def _may_enter_final(self) -> np.ndarray | bool:
        """Which landings may enter the final phase (all: a landing of ``indi-soft`` always may)."""
        return True

    def _increments(self, x: SimpleNamespace) -> tuple[Any, Any, Any, Any, tuple[np.ndarray, ...]]:
        p, est, m, h_m = self.p, self._estimator, x.m, x.h_m
        final, rolling = self._final, self._rolling
        y1 = est.v_h_mps / h_m
        y1_dot = est.a_h_mps2 / h_m - y1 * y1  # d(hdot/h)/dt
        nu1 = p.k1_per_s * (self._descent_reference(x, y1) - y1)
        du1 = indi_increment(nu1, y1_dot, x.g1)
        overdue = rolling & (x.t_s - self._roll_t0_s >= self._rolls.duration_s + self._plans.hold_s
                             + p.contact_watchdog_s)  # fmt: skip
        tracking = final & ~overdue
        if tracking.any():
            v_ref, k = p.final_speed_mps, p.k_vz_per_s
            terminal = tracking & rolling
            if terminal.any():  # roll and hold: feet down when the lateral speed is 0
                speed = terminal_descent_speed(self._rolls, x.t_s - self._roll_t0_s, est.v_y_mps, g_mps2=p.g_mps2,
                                               height_to_go_m=m.h - p.h_contact_m, hold_s=self._plans.hold_s,
                                               t_min_s=p.terminal_min_s)  # fmt: skip
                speed = np.minimum(np.maximum(speed, p.terminal_speed_min_mps), p.terminal_speed_max_mps)
                v_ref, k = np.where(terminal, speed, v_ref), np.where(terminal, p.k_vz_terminal_per_s, k)
            self._v_ref_mps = np.where(tracking, v_ref, self._v_ref_mps)
            du1 = np.where(tracking, self._vertical_speed_increment(-v_ref, k, m.phi), du1)
        if overdue.any():  # contact overdue: descend relative to the terrain, so contact comes when timing was off
            nu_h = p.k_vz_per_s * (-p.final_speed_mps - est.v_h_mps)
            du1 = np.where(overdue, indi_increment(nu_h, est.a_h_mps2, x.g1 * h_m), du1)
        u2, phi_cmd = self._roll_moment(x)
        values = (final.astype(np.float64), y1, y1_dot, est.v_h_mps, est.v_y_mps, est.v_z_mps, est.y_m,
                  est.bias_h_mps2, np.minimum(self._t_go_s, 1e3), phi_cmd, -self._v_ref_mps)  # fmt: skip
        return x.a1_N, du1, 0.0, u2, values

    def _vertical_speed_increment(self, vz_ref_mps: Any, k_per_s: Any, phi_rad: np.ndarray) -> np.ndarray:
        """du1 [N] of the final phase's law: INDI on the estimated world vertical speed (up positive),
        nu = k (vz_ref - vZ), du1 = (nu - Zddot)/(cos(phi)/m)."""
        est = self._estimator
        return indi_increment(k_per_s * (vz_ref_mps - est.v_z_mps), est.a_z_mps2, np.cos(phi_rad) / self.p.m_kg)

    def _descent_reference(self, x: SimpleNamespace, y1_per_s: np.ndarray) -> np.ndarray:
        """The divergence the descent tracks [1/s] at the estimated ``y1_per_s``: the setpoint theta*."""
        return self.p.setpoint_per_s

    def _roll_moment(self, x: SimpleNamespace) -> tuple[np.ndarray, np.ndarray]:
        """(u2 [N.m] within +-u2_max, roll reference [rad]): lateral guidance's tilt, or the roll manoeuvre."""
        p, m, est, plans = self.p, x.m, self._estimator, self._plans
        with np.errstate(invalid="ignore"):  # (t_go is inf until the final phase: the reference rests there)
            y_ref, v_ref, _ = lateral_reference(plans, self._t_go_s)
            # the acceleration is asked for one attitude-loop lag (kd/kp) ahead, so the tilt is there in time
            a_ref = lateral_reference(plans, self._t_go_s - self._attitude_lag_s)[2]
        a_cmd = a_ref + p.lateral_kp_per_s2 * (y_ref - est.y_m) + p.lateral_kd_per_s * (v_ref - est.v_y_mps)
        tilt_max = self._tilt_max_rad + np.where(self._final, np.abs(plans.alpha_rad), 0.0)
        phi_ref = np.minimum(np.maximum(-np.arctan(a_cmd / p.g_mps2), -tilt_max), tilt_max)
        u2 = attitude_hold_Nm(m.phi - phi_ref, m.omega, p.attitude_hold_kp_per_s2, p.attitude_hold_kd_per_s,
                              p.Ixx_kgm2)  # fmt: skip
        rolling = self._rolling
        if rolling.any():
            tau_s = x.t_s - self._roll_t0_s
            phi_roll, omega_ref, _ = self._rolls.at(tau_s)
            accel_ref = self._rolls.at(tau_s + 0.5 * x.dt_s)[2]  # the held moment acts over the coming period
            u2_roll = p.Ixx_kgm2 * accel_ref + attitude_hold_Nm(
                m.phi - phi_roll, m.omega - omega_ref, p.roll_kp_per_s2, p.roll_kd_per_s, p.Ixx_kgm2
            )
            u2, phi_ref = np.where(rolling, u2_roll, u2), np.where(rolling, phi_roll, phi_ref)
        return np.minimum(np.maximum(u2, -p.u2_max_Nm), p.u2_max_Nm), phi_ref

    def _roll_demand(self, roll: np.ndarray, hold: np.ndarray, law_u2_Nm: np.ndarray, m: Any) -> np.ndarray:
        """The law's roll moment in every phase (attitude loop, manoeuvre), already within the limit."""
        return law_u2_Nm
