"""INDI on the local flow divergences (Section 3.2 of the paper), touchdown strategy from :mod:`.stepper`."""

from __future__ import annotations

from typing import ClassVar

from .config import IndiConfig
from .filters import make_filter
from .stepper import LandingController, StepInputs


def indi_increment(nu: float, y_dot: float, g: float) -> float:
    """The INDI control increment du = (nu - y_dot)/g (`eq:delta_virtual_in2`, `eq:INDIcontrolOutputIncre`)."""
    return (nu - y_dot) / g


class IndiController(LandingController):
    """Thrust from y1, roll moment from y2, incrementally around the synchronised modelled inputs.

    nu1 = k1 (theta* - y1), nu2 = -k2 y2 (`eq:virtual_in2` prints k2 (theta_R - theta_L) = k2 (-y2), which
    contradicts itself; -k2 y2 is the stabilising form); du = (nu - y_dot)/g (`eq:delta_virtual_in2`);
    u_k = u_fs + du (`eq:control_input`), where u_fs is the modelled actuator output under the last saturated
    command passed through the same filter as the output derivative (synchronisation; with
    ``finite_difference`` it is the modelled actuator output itself).
    """

    config_type: ClassVar[type[IndiConfig]] = IndiConfig
    config: IndiConfig
    law_signals: ClassVar[tuple[str, ...]] = ("nu1", "nu2", "u1_fs", "u2_fs")

    def _configure_law(self) -> None:
        cfg = self.config
        self._input_filter1 = make_filter(cfg.derivative, cfg.derivative_cutoff_hz)
        self._input_filter2 = make_filter(cfg.derivative, cfg.derivative_cutoff_hz)

    def _reset_law(self) -> None:
        self._input_filter1.reset(self._u1_N)
        self._input_filter2.reset(self._u2_Nm)

    def _increments(self, x: StepInputs) -> tuple[float, float, float, float, tuple[float, ...]]:
        cfg = self.config
        u1_fs = self._input_filter1.update(x.a1_N, x.dt_s)[0]
        u2_fs = self._input_filter2.update(x.a2_Nm, x.dt_s)[0]
        nu1 = cfg.k1_per_s * (cfg.setpoint_per_s - x.y1)
        nu2 = -cfg.k2_per_s * x.y2
        du1 = indi_increment(nu1, x.y1_dot, x.g1)
        du2 = indi_increment(nu2, x.y2_dot, x.g2)
        return u1_fs, du1, u2_fs, du2, (nu1, nu2, u1_fs, u2_fs)
