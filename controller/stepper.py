"""The per-step frame INDI and PID share: outputs, derivative estimates, engagement, allocation, limits.

A subclass supplies only its control law (:meth:`LandingController._increments`): the base input and the
increment of each channel, from the step's :class:`StepInputs`. Everything else (the order of stages, the
actuator model, the touchdown strategy, saturation, attitude hold, the signal record) is here, once.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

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
    "u1_demand_N",
    "u2_demand_Nm",
    "u1_saturated",
    "u2_saturated",
    "roll_engaged",
    "drift_engaged",
    "attitude_hold_active",
)


def control_period_s(t_s: float, t_prev_s: float | None) -> float:
    """The control period ending at ``t_s``: the time since the previous step (or the reset) [s]; raises when
    the controller was not reset, or when time went backwards."""
    if t_prev_s is None:
        raise RuntimeError("controller: reset() must be called before step()")
    dt_s = t_s - t_prev_s
    if (dt_s < 0.0).any() if isinstance(dt_s, np.ndarray) else dt_s < 0.0:  # (arrays: a time per landing)
        raise ValueError(f"controller: time went backwards (t = {t_s!r} s after {t_prev_s!r} s)")
    return dt_s


class StepInputs:
    """What a control law sees in one step (one object per controller, refilled every step).

    ``m`` the step's measurements, ``t_s`` its time and ``dt_s`` the control period; ``h_m`` the height source
    floored at ``h_min_m``; ``y*`` outputs [1/s] and ``y*_dot`` their derivative estimates [1/s^2]; ``a1_N``,
    ``a2_Nm`` the actuator model's outputs under the last saturated commands; ``g1``, ``g2``, ``g3`` the control
    effectiveness; ``roll`` whether roll control is engaged.
    """

    __slots__ = ("a1_N", "a2_Nm", "dt_s", "g1", "g2", "g3", "h_m", "m", "roll", "t_s", "y1", "y1_dot", "y2",
                 "y2_dot", "y3", "y3_dot")  # fmt: skip

    def __init__(self) -> None:
        self.m = Measurements()
        self.t_s = self.dt_s = self.h_m = 0.0
        self.y1 = self.y2 = self.y3 = self.y1_dot = self.y2_dot = self.y3_dot = 0.0
        self.a1_N = self.a2_Nm = self.g1 = self.g2 = self.g3 = 0.0
        self.roll = False


class LandingController:
    """Base of the INDI and PID controllers; implements :class:`~slopeland.controller.base.Controller`.

    Stages per step: outputs (`eq:output`, `eq:y3`) -> derivative estimates -> actuator model advanced under
    the last (saturated) command -> engagement -> effectiveness (`eq:y1_derivative`, `eq:y3`) -> the law's
    increments -> drift allocation (`eq:control_input3`) -> saturation. The control period is the difference
    of successive ``t_s`` values (no ``step_s`` setting); a step at the reset time uses the reset state.
    ``u1_demand_N``/``u2_demand_Nm`` record the commands before saturation (what the law asked for).
    """

    config_type: ClassVar[type[CommonConfig]] = CommonConfig
    law_signals: ClassVar[tuple[str, ...]] = ()

    def __init__(self) -> None:
        self.signal_names: tuple[str, ...] = COMMON_SIGNALS + self.law_signals
        self._inputs = StepInputs()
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
        cfg = self.config
        m = measurements
        x = self._sense(t_s, m)
        base1, du1, base2, du2, law_values = self._increments(x)
        nu3 = -cfg.k3_per_s * x.y3  # eq:virtual_in3
        if self._engagement.drift:
            du1_total, du1_drift = allocate_thrust(
                cfg.drift_compensation, du1, x.g1, nu3 - x.y3_dot, x.g3, cfg.drift_weight
            )
        else:
            du1_total, du1_drift = du1, 0.0
        u1_raw = base1 + du1_total  # eq:control_input / eq:control_input3
        hold = not x.roll and cfg.attitude_hold
        u2_raw = self._roll_demand(x.roll, hold, base2 + du2, m)
        u1 = clamp(u1_raw, cfg.u1_min_N, cfg.u1_max_N)
        u2 = clamp(u2_raw, -cfg.u2_max_Nm, cfg.u2_max_Nm)
        self._u1_N, self._u2_Nm = u1, u2
        self._signals = (
            x.y1, x.y2, x.y3, x.y1_dot, x.y2_dot, x.y3_dot, nu3, x.g1, x.g2, x.g3,
            du1, du2 if x.roll else 0.0, du1_drift, u1_raw, u2_raw,
            float(u1 != u1_raw), float(u2 != u2_raw), float(x.roll), float(self._engagement.drift), float(hold),
            *law_values,
        )  # fmt: skip
        return u1, u2

    def _sense(self, t_s: float, m: Measurements) -> StepInputs:
        """Outputs, derivative estimates, actuator model, engagement and effectiveness of this step."""
        dt_s = control_period_s(t_s, self._t_prev_s)
        self._t_prev_s = t_s
        cfg = self.config
        x = self._inputs
        f1, f2, f3 = self._output_filters
        y1, y2, y3 = outputs(m)
        x.m, x.t_s, x.dt_s = m, t_s, dt_s
        x.y1, x.y2, x.y3 = y1, y2, y3
        x.y1_dot = f1.update(y1, dt_s)[1]
        x.y2_dot = f2.update(y2, dt_s)[1]
        x.y3_dot = f3.update(y3, dt_s)[1]
        x.a1_N = self._actuator1.advance(self._u1_N, dt_s)
        x.a2_Nm = self._actuator2.advance(self._u2_Nm, dt_s)
        self._engagement.update(y2, m.phi)
        x.roll = self._engagement.roll
        x.h_m = h_m = m.h if m.h > cfg.h_min_m else cfg.h_min_m
        x.g1, x.g2, x.g3 = effectiveness(
            self._exact, m.phi, m.alpha, h_m, m_kg=cfg.m_kg, Ixx_kgm2=cfg.Ixx_kgm2, b_c_m=cfg.b_c_m
        )
        return x

    def _roll_demand(self, roll: bool, hold: bool, law_u2_Nm: float, m: Measurements) -> float:
        """The roll moment asked for before saturation: the law once engaged, else attitude hold or 0."""
        cfg = self.config
        if roll:
            return law_u2_Nm  # eq:control_input
        if hold:
            return attitude_hold_Nm(m.phi, m.omega, cfg.attitude_hold_kp_per_s2, cfg.attitude_hold_kd_per_s,
                                    cfg.Ixx_kgm2)  # fmt: skip
        return 0.0

    def signal_values(self) -> tuple[float, ...]:
        """Signals of the last step, aligned with :attr:`signal_names`."""
        return self._signals

    def initial_command(self) -> tuple[float, float]:
        """The command the runner sets during initialisation: the thrust assumed at reset, no roll moment."""
        return self.config.u1_reset_N, 0.0

    # --- the control law (subclasses) ---

    def _configure_law(self) -> None:
        """Build the law's own components from ``self.config``."""

    def _reset_law(self) -> None:
        """Clear the law's own state (``self._u1_N`` / ``self._u2_Nm`` already hold the reset commands)."""

    def _increments(self, x: StepInputs) -> tuple[float, float, float, float, tuple[float, ...]]:
        """(base1 [N], du1 [N], base2 [N.m], du2 [N.m], law signal values); u = base + du before limits.

        ``x.a1_N``, ``x.a2_Nm``: the actuator model's outputs under the last saturated commands (``self._u1_N``,
        ``self._u2_Nm`` still hold those commands).
        """
        raise NotImplementedError
