"""The controller's own actuator model: first-order lag per channel (tau = 0: ideal)."""

from __future__ import annotations

import math


class FirstOrderLag:
    """a' = (u - a)/tau, with the command u held over each control period (exact discretisation)."""

    def __init__(self, tau_s: float) -> None:
        self._tau_s = tau_s
        self.output = 0.0

    def reset(self, a0: float) -> None:
        """Start at rest at ``a0``."""
        self.output = a0

    def advance(self, command: float, dt_s: float) -> float:
        """Apply ``command`` for dt_s; return the modelled actuator output at the end."""
        if self._tau_s == 0.0:
            self.output = command
        elif dt_s > 0.0:
            self.output = command + (self.output - command) * math.exp(-dt_s / self._tau_s)
        return self.output
