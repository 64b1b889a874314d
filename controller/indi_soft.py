"""``indi-soft``: the paper's INDI divergence descent on late-frame estimates, then a timed touchdown manoeuvre.

Per step (on top of the shared frame of :mod:`.stepper`):

1. estimation (:mod:`.estimator`): vertical and lateral velocity from the camera frames, fused at their time
   stamps and predicted to the control instant with the modelled thrust and the IMU roll;
2. descent (until the height source reads ``final_height_m``): thrust by INDI on the estimated mean divergence,
   y1 = hdot/h, y1_dot = hddot/h - y1^2, nu1 = k1 (theta* - y1), du1 = (nu1 - y1_dot)/g1
   (`eq:y1_derivative`, `eq:delta_virtual_in2`, `eq:control_input`);
3. final phase: thrust by INDI on the world vertical speed, nu = k_vz (-v_f - vZ), du1 = (nu - Zddot)/(cos(phi)/m);
   the touchdown manoeuvre of :mod:`.final_phase` is timed by the predicted time to its roll start,
   t_go = (h + Y tan(alpha) - z_s)/v_f;
4. attitude: before the roll, the lateral guidance Yddot* = a_ref + kp (Y_ref - Y) + kd (v_ref - vY) becomes the
   tilt phi* = -atan(Yddot*/g) (|phi*| <= tilt_max), held by u2 = -Ixx (kp (phi - phi*) + kd omega); during
   the roll, the bang-bang profile's feedforward Ixx phi_ref'' plus tracking feedback; every roll moment is
   limited to u2_max_Nm by the law itself, so a bang-bang demand is exactly the limit.

The sensed inputs are those of the paper's vehicle (two local divergences, ventral flow, IMU roll and rate) and
the paper's height and slope oracle (``Measurements.h`` as the flows' metric scale and in the effectiveness,
``Measurements.alpha`` as the alignment target); it never reads plant truth.
"""

from __future__ import annotations

import math
from typing import ClassVar

from .base import Measurements
from .config import IndiSoftConfig
from .estimator import FlowEstimator
from .final_phase import RollProfile, TouchdownPlan, planned_touchdown, terminal_descent_speed
from .indi import indi_increment
from .stepper import LandingController, StepInputs
from .touchdown import attitude_hold_Nm, clamp


class IndiSoftController(LandingController):
    """INDI divergence descent, then constant-speed final phase with a pre-compensated, timed roll to the slope."""

    config_type: ClassVar[type[IndiSoftConfig]] = IndiSoftConfig
    config: IndiSoftConfig
    law_signals: ClassVar[tuple[str, ...]] = (
        "final_phase",
        "y1_est",
        "y1_dot_est",
        "vh_est",
        "vy_est",
        "vz_est",
        "y_est",
        "bias_h",
        "t_go",
        "phi_cmd",
        "vz_ref",
    )
    event_names: ClassVar[tuple[str, ...]] = ("final_phase",)  # roll/drift engagement are events always

    def _configure_law(self) -> None:
        cfg = self.config
        self._estimator = FlowEstimator(
            cfg.m_kg,
            cfg.g_mps2,
            cfg.b_c_m,
            div_noise_per_s=cfg.div_noise_per_s,
            flow_noise_prop=cfg.flow_noise_prop,
            ventral_noise_per_s=cfg.ventral_noise_per_s,
            accel_psd=cfg.accel_psd_m2ps3,
            bias_psd=cfg.bias_psd_m2ps5,
        )
        self._roll_accel_rad_s2 = cfg.roll_torque_fraction * cfg.u2_max_Nm / cfg.Ixx_kgm2
        self._tilt_max_rad = math.radians(cfg.tilt_max_deg)
        self._attitude_lag_s = cfg.attitude_hold_kd_per_s / cfg.attitude_hold_kp_per_s2
        self._reset_law()

    def _reset_law(self) -> None:
        self._final = False
        self._plan = self._make_plan(0.0)
        self._roll: RollProfile | None = None
        self._roll_t0_s = 0.0
        self._t_go_s = math.inf
        self._v_ref_mps = 0.0

    def reset(self, t0_s: float, measurements: Measurements) -> None:
        """Start a landing: the shared frame's reset, the estimator from the first frame, the plan for the slope.

        The plan is made now (the descent already holds its rest position) and again when the final phase starts.
        """
        super().reset(t0_s, measurements)
        self._estimator.reset(t0_s, measurements)
        self._plan = self._make_plan(measurements.alpha)

    def _make_plan(self, alpha_rad: float) -> TouchdownPlan:
        cfg = self.config
        return planned_touchdown(alpha_rad, speed_mps=cfg.final_speed_mps, g_mps2=cfg.g_mps2,
                                 roll_accel_rad_s2=self._roll_accel_rad_s2, build_s=cfg.build_time_s,
                                 hold_s=cfg.hold_time_s, h_contact_m=cfg.h_contact_m, b_c_m=cfg.b_c_m,
                                 clearance_m=cfg.clearance_m)  # fmt: skip

    def _sense(self, t_s: float, m: Measurements) -> StepInputs:
        """The shared stage, then estimation and the phase logic; roll engagement is the manoeuvre's start."""
        x = super()._sense(t_s, m)
        self._estimator.update(t_s, m, x.a1_N)
        self._advance_phase(t_s, m, x)
        x.roll = self._roll is not None
        return x

    def _advance_phase(self, t_s: float, m: Measurements, x: StepInputs) -> None:
        """The final phase from ``final_height_m`` down, and the roll start when the predicted t_go reaches 0."""
        cfg = self.config
        est = self._estimator
        if not self._final and m.h <= cfg.final_height_m:
            self._final = True
            self._plan = self._make_plan(m.alpha)
        if self._final and self._roll is None:
            z_rel_m = m.h + est.y_m * math.tan(m.alpha)  # altitude above the terrain below the start point
            self._t_go_s = (z_rel_m - self._plan.z_start_m) / cfg.final_speed_mps
            if self._t_go_s <= 0.5 * x.dt_s:  # the control instant nearest the planned roll start
                self._roll = RollProfile(m.phi, m.alpha, self._roll_accel_rad_s2)
                self._roll_t0_s = t_s

    def _increments(self, x: StepInputs) -> tuple[float, float, float, float, tuple[float, ...]]:
        cfg = self.config
        est = self._estimator
        m, h_m = x.m, x.h_m
        y1 = est.v_h_mps / h_m
        y1_dot = est.a_h_mps2 / h_m - y1 * y1  # d(hdot/h)/dt
        if not self._final:
            nu1 = cfg.k1_per_s * (self._descent_reference(x, y1) - y1)
            du1 = indi_increment(nu1, y1_dot, x.g1)
        elif not self._overdue(x.t_s):
            v_ref, k = cfg.final_speed_mps, cfg.k_vz_per_s
            if self._roll is not None:  # roll and hold: feet down when the lateral speed is 0
                v_ref = clamp(
                    terminal_descent_speed(self._roll, x.t_s - self._roll_t0_s, est.v_y_mps, g_mps2=cfg.g_mps2,
                                           height_to_go_m=m.h - cfg.h_contact_m, hold_s=self._plan.hold_s,
                                           t_min_s=cfg.terminal_min_s),
                    cfg.terminal_speed_min_mps, cfg.terminal_speed_max_mps)  # fmt: skip
                k = cfg.k_vz_terminal_per_s
            self._v_ref_mps = v_ref
            du1 = self._vertical_speed_increment(-v_ref, k, m.phi)
        else:  # contact overdue: descend relative to the terrain, so contact comes even when the timing was off
            nu_h = cfg.k_vz_per_s * (-cfg.final_speed_mps - est.v_h_mps)
            du1 = indi_increment(nu_h, est.a_h_mps2, x.g1 * h_m)
        u2, phi_cmd = self._roll_moment(x)
        values = (float(self._final), y1, y1_dot, est.v_h_mps, est.v_y_mps, est.v_z_mps, est.y_m,
                  est.bias_h_mps2, min(self._t_go_s, 1e3), phi_cmd, -self._v_ref_mps)  # fmt: skip
        return x.a1_N, du1, 0.0, u2, values

    def _vertical_speed_increment(self, vz_ref_mps: float, k_per_s: float, phi_rad: float) -> float:
        """du1 [N] of the final phase's law: INDI on the estimated world vertical speed (up positive),
        nu = k (vz_ref - vZ), du1 = (nu - Zddot)/(cos(phi)/m)."""
        est = self._estimator
        return indi_increment(k_per_s * (vz_ref_mps - est.v_z_mps), est.a_z_mps2, math.cos(phi_rad) / self.config.m_kg)

    def _descent_reference(self, x: StepInputs, y1_per_s: float) -> float:
        """The divergence the descent tracks [1/s] at the estimated ``y1_per_s``: the setpoint theta*."""
        return self.config.setpoint_per_s

    def _overdue(self, t_s: float) -> bool:
        """No contact yet at ``t_s`` although the planned hold after the roll has passed by ``contact_watchdog_s``."""
        if self._roll is None:
            return False
        late_s = self._roll.duration_s + self._plan.hold_s + self.config.contact_watchdog_s
        return t_s - self._roll_t0_s >= late_s

    def _roll_moment(self, x: StepInputs) -> tuple[float, float]:
        """(u2 [N.m] within +-u2_max, roll reference [rad]): lateral guidance's tilt, or the roll manoeuvre."""
        cfg = self.config
        m = x.m
        if self._roll is None:
            est = self._estimator
            plan = self._plan
            y_ref, v_ref, _ = plan.lateral_reference(self._t_go_s)
            # the acceleration is asked for one attitude-loop lag (kd/kp) ahead, so the tilt is there in time
            a_ref = plan.lateral_reference(self._t_go_s - self._attitude_lag_s)[2]
            a_cmd = a_ref + cfg.lateral_kp_per_s2 * (y_ref - est.y_m) + cfg.lateral_kd_per_s * (v_ref - est.v_y_mps)
            tilt_max = self._tilt_max_rad + (abs(plan.alpha_rad) if self._final else 0.0)
            phi_ref = clamp(-math.atan(a_cmd / cfg.g_mps2), -tilt_max, tilt_max)
            u2 = attitude_hold_Nm(m.phi - phi_ref, m.omega, cfg.attitude_hold_kp_per_s2, cfg.attitude_hold_kd_per_s,
                                  cfg.Ixx_kgm2)  # fmt: skip
        else:
            tau_s = x.t_s - self._roll_t0_s
            phi_ref, omega_ref, _ = self._roll.at(tau_s)
            accel_ref = self._roll.at(tau_s + 0.5 * x.dt_s)[2]  # the held moment acts over the coming period
            u2 = cfg.Ixx_kgm2 * accel_ref + attitude_hold_Nm(
                m.phi - phi_ref, m.omega - omega_ref, cfg.roll_kp_per_s2, cfg.roll_kd_per_s, cfg.Ixx_kgm2
            )
        return clamp(u2, -cfg.u2_max_Nm, cfg.u2_max_Nm), phi_ref

    def _roll_demand(self, roll: bool, hold: bool, law_u2_Nm: float, m: Measurements) -> float:
        """The law's roll moment in every phase (attitude loop, manoeuvre), already within the limit."""
        return law_u2_Nm
