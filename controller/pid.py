"""PID baseline: PID on y1 for thrust, on y2 for roll (same engagement, drift path and limits as INDI)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from .config import PidConfig
from .stepper import LandingController, StepInputs


class IncrementalPid:
    """PID in velocity form: du = kp (e_k - e_{k-1}) + ki e_k dt + kd (edot_k - edot_{k-1}).

    Added to the last saturated command it equals the positional PID u = kp e + ki int(e) + kd edot started
    from the reset command (previous error and rate start at 0), and it cannot wind up: nothing accumulates
    beyond the command the actuator actually got.
    """

    def __init__(self, kp: float, ki: float, kd: float) -> None:
        self._kp, self._ki, self._kd = kp, ki, kd
        self.reset()

    def reset(self) -> None:
        """Forget the previous error (the next increment includes the full P and D terms)."""
        self._e_prev = 0.0
        self._edot_prev = 0.0

    def reset_where(self, starting: np.ndarray) -> None:
        """:meth:`reset` for the landings ``starting`` (arrays over landings); the others keep their errors."""
        self._e_prev = np.where(starting, 0.0, self._e_prev)
        self._edot_prev = np.where(starting, 0.0, self._edot_prev)

    def increment(self, e: Any, e_dot: Any, dt_s: Any) -> tuple[Any, Any, Any]:
        """The (P, I, D) parts of the increment for error ``e`` and its rate ``e_dot`` (floats, or arrays over
        landings with array gains)."""
        terms = (self._kp * (e - self._e_prev), self._ki * e * dt_s, self._kd * (e_dot - self._edot_prev))
        self._e_prev, self._edot_prev = e, e_dot
        return terms

    def increment_where(self, active: np.ndarray, e: np.ndarray, e_dot: np.ndarray,
                        dt_s: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """:meth:`increment` for the landings ``active`` (arrays over landings); the others are reset, as
        :meth:`reset` does for one landing, and get no increment."""
        terms = self.increment(e, e_dot, dt_s)
        self._e_prev = np.where(active, self._e_prev, 0.0)
        self._edot_prev = np.where(active, self._edot_prev, 0.0)
        return tuple(np.where(active, term, 0.0) for term in terms)  # type: ignore[return-value]


class PidController(LandingController):
    """u1 = u1_reset + PID(theta* - y1), u2 = PID(-y2) once roll is engaged; derivative on the measurement."""

    config_type: ClassVar[type[PidConfig]] = PidConfig
    config: PidConfig
    law_signals: ClassVar[tuple[str, ...]] = (
        "e1",
        "e2",
        "du1_p",
        "du1_i",
        "du1_d",
        "du2_p",
        "du2_i",
        "du2_d",
    )

    def _configure_law(self) -> None:
        cfg = self.config
        self._pid1 = IncrementalPid(cfg.kp1_Ns, cfg.ki1_N, cfg.kd1_Ns2)
        self._pid2 = IncrementalPid(cfg.kp2_Nms, cfg.ki2_Nm, cfg.kd2_Nms2)

    def _reset_law(self) -> None:
        self._pid1.reset()
        self._pid2.reset()

    def _increments(self, x: StepInputs) -> tuple[float, float, float, float, tuple[float, ...]]:
        e1 = self.config.setpoint_per_s - x.y1
        e2 = -x.y2
        p1, i1, d1 = self._pid1.increment(e1, -x.y1_dot, x.dt_s)
        if x.roll:
            p2, i2, d2 = self._pid2.increment(e2, -x.y2_dot, x.dt_s)
        else:
            self._pid2.reset()
            p2 = i2 = d2 = 0.0
        values = (e1, e2, p1, i1, d1, p2, i2, d2)
        return self._u1_N, p1 + i1 + d1, self._u2_Nm, p2 + i2 + d2, values
