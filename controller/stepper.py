"""The per-step frame INDI and PID share: outputs, derivative estimates, engagement, allocation, limits.

A subclass supplies only its control law (:meth:`LandingController._increments`): the base input and the
increment of each channel. Everything else (the order of stages, the actuator model, the touchdown strategy,
saturation, attitude hold, the signal record) is here, once.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from .actuator import FirstOrderLag
from .base import Measurements
from .config import CommonConfig
from .filters import make_filter
from .outputs import effectiveness, outputs
from .touchdown import Engagement, allocate_thrust, attitude_hold_Nm, clamp

COMMON_SIGNALS = (
    "y1",
    "y2",
    "y3",
    "y1_dot",
    "y2_dot",
    "y3_dot",
    "nu3",
    "g1",
    "g2",
    "g3",
    "du1",
    "du2",
    "du1_drift",
    "u1_saturated",
    "u2_saturated",
    "roll_engaged",
    "drift_engaged",
    "attitude_hold_active",
)


class LandingController:
    """Base of the INDI and PID controllers; implements :class:`~slopeland.controller.base.Controller`.

    Stages per step: outputs (`eq:output`, `eq:y3`) -> derivative estimates -> actuator model advanced under
    the last (saturated) command -> engagement -> effectiveness (`eq:y1_derivative`, `eq:y3`) -> the law's
    increments -> drift allocation (`eq:control_input3`) -> saturation. The control period is the difference
    of successive ``t_s`` values (no ``step_s`` setting); a step at the reset time uses the reset state.
    """

    config_type: ClassVar[type[CommonConfig]] = CommonConfig
    law_signals: ClassVar[tuple[str, ...]] = ()

    def __init__(self) -> None:
        self.signal_names: tuple[str, ...] = COMMON_SIGNALS + self.law_signals
        self.configure({})

    def configure(self, settings: Mapping[str, Any]) -> None:
        """Validate ``settings`` (see :mod:`slopeland.controller.config`) and rebuild all components."""
        cfg = self.config_type.from_settings(settings)
        self.config = cfg
        self._output_filters = tuple(make_filter(cfg.derivative, cfg.derivative_cutoff_hz) for _ in range(3))
        self._actuator1 = FirstOrderLag(cfg.tau_u1_s)
        self._actuator2 = FirstOrderLag(cfg.tau_u2_s)
        self._engagement = Engagement(cfg.epsilon_y_per_s, cfg.drift_compensation != "off", cfg.drift_min_abs_sin_phi)
        self._exact = cfg.effectiveness == "exact"
        self._configure_law()
        self._t_prev_s: float | None = None
        self._u1_N = cfg.u1_reset_N
        self._u2_Nm = 0.0
        self._signals = (0.0,) * len(self.signal_names)

    def reset(self, t0_s: float, measurements: Measurements) -> None:
        """Start a landing at ``t0_s``: outputs at rest at their first values, u1 = ``u1_reset_N``, u2 = 0."""
        for output_filter, y in zip(self._output_filters, outputs(measurements), strict=True):
            output_filter.reset(y)
        self._u1_N = self.config.u1_reset_N
        self._u2_Nm = 0.0
        self._actuator1.reset(self._u1_N)
        self._actuator2.reset(0.0)
        self._engagement.reset()
        self._reset_law()
        self._t_prev_s = t0_s
        self._signals = (0.0,) * len(self.signal_names)

    def step(self, t_s: float, measurements: Measurements) -> tuple[float, float]:
        """Commands (u1 [N], u2 [N.m]) for the period starting at ``t_s``."""
        if self._t_prev_s is None:
            raise RuntimeError("controller: reset() must be called before step()")
        dt_s = t_s - self._t_prev_s
        if dt_s < 0.0:
            raise ValueError(f"controller: time went backwards (t = {t_s!r} s after {self._t_prev_s!r} s)")
        self._t_prev_s = t_s
        cfg = self.config
        m = measurements
        f1, f2, f3 = self._output_filters
        y1, y2, y3 = outputs(m)
        y1_dot = f1.update(y1, dt_s)[1]
        y2_dot = f2.update(y2, dt_s)[1]
        y3_dot = f3.update(y3, dt_s)[1]
        a1 = self._actuator1.advance(self._u1_N, dt_s)
        a2 = self._actuator2.advance(self._u2_Nm, dt_s)
        engagement = self._engagement
        engagement.update(y2, m.phi)
        roll, drift = engagement.roll, engagement.drift
        h_m = m.h if m.h > cfg.h_min_m else cfg.h_min_m
        g1, g2, g3 = effectiveness(self._exact, m.phi, m.alpha, h_m, cfg.m_kg, cfg.Ixx_kgm2, cfg.b_c_m)

        base1, du1, base2, du2, law_values = self._increments(dt_s, y1, y2, y1_dot, y2_dot, a1, a2, g1, g2, roll)

        nu3 = -cfg.k3_per_s * y3  # eq:virtual_in3
        if drift:
            du1_total, du1_drift = allocate_thrust(cfg.drift_compensation, du1, g1, nu3 - y3_dot, g3, cfg.drift_weight)
        else:
            du1_total, du1_drift = du1, 0.0
        u1_raw = base1 + du1_total  # eq:control_input / eq:control_input3
        u1 = clamp(u1_raw, cfg.u1_min_N, cfg.u1_max_N)
        hold = not roll and cfg.attitude_hold
        if roll:
            u2_raw = base2 + du2  # eq:control_input
        elif hold:
            u2_raw = attitude_hold_Nm(
                m.phi, m.omega, cfg.attitude_hold_kp_per_s2, cfg.attitude_hold_kd_per_s, cfg.Ixx_kgm2
            )
        else:
            u2_raw = 0.0
        u2 = clamp(u2_raw, -cfg.u2_max_Nm, cfg.u2_max_Nm)
        self._u1_N, self._u2_Nm = u1, u2

        self._signals = (
            y1,
            y2,
            y3,
            y1_dot,
            y2_dot,
            y3_dot,
            nu3,
            g1,
            g2,
            g3,
            du1,
            du2 if roll else 0.0,
            du1_drift,
            float(u1 != u1_raw),
            float(u2 != u2_raw),
            float(roll),
            float(drift),
            float(hold),
            *law_values,
        )
        return u1, u2

    def signal_values(self) -> tuple[float, ...]:
        """Signals of the last step, aligned with :attr:`signal_names`."""
        return self._signals

    # --- the control law (subclasses) ---

    def _configure_law(self) -> None:
        """Build the law's own components from ``self.config``."""

    def _reset_law(self) -> None:
        """Clear the law's own state (``self._u1_N`` / ``self._u2_Nm`` already hold the reset commands)."""

    def _increments(
        self,
        dt_s: float,
        y1: float,
        y2: float,
        y1_dot: float,
        y2_dot: float,
        a1_N: float,
        a2_Nm: float,
        g1: float,
        g2: float,
        roll: bool,
    ) -> tuple[float, float, float, float, tuple[float, ...]]:
        """(base1 [N], du1 [N], base2 [N.m], du2 [N.m], law signal values); u = base + du before limits.

        a1_N, a2_Nm: the actuator model's outputs under the last saturated commands (``self._u1_N``,
        ``self._u2_Nm`` still hold those commands).
        """
        raise NotImplementedError
