"""Output-derivative estimators; the INDI runs the same estimator on its modelled inputs (synchronisation).

Each estimator maps a sampled signal x_k to (x_f, xdot_f): a filtered value and a derivative estimate.
``update(x, dt_s)`` advances by the elapsed time dt_s since the previous sample (dt_s = 0: no new information,
the last estimate is returned).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

BUTTERWORTH_DAMPING = 1.0 / math.sqrt(2.0)


class DerivativeFilter(Protocol):
    """A filter giving a value and a derivative estimate per sample."""

    def reset(self, x0: float) -> None:
        """Start at rest at ``x0`` (derivative 0)."""
        ...

    def update(self, x: float, dt_s: float) -> tuple[float, float]:
        """Take sample ``x`` (dt_s after the previous one); return (filtered value, derivative)."""
        ...


def _zero_like(x0: Any) -> Any:
    """0.0 for a sample, zeros for samples of many landings (so the first derivative is an array too)."""
    return np.zeros_like(x0, dtype=np.float64) if isinstance(x0, np.ndarray) else 0.0


class FiniteDifference:
    """Unfiltered: value x_k, derivative (x_k - x_{k-1})/dt (the mean derivative over the last period)."""

    def __init__(self) -> None:
        self.reset(0.0)

    def reset(self, x0: Any) -> None:
        self._x = x0
        self._rate = _zero_like(x0)

    def update(self, x: float, dt_s: float) -> tuple[float, float]:
        if dt_s > 0.0:
            self._rate = (x - self._x) / dt_s
            self._x = x
        return self._x, self._rate


class Butterworth2:
    """2nd-order Butterworth low-pass with its derivative as second state, discretised with Tustin.

    Continuous model: v' = r, r' = w^2 (x - v) - 2 zeta w r with w = 2 pi f_c, zeta = 1/sqrt(2); v is the
    filtered value, r the filtered derivative (no extra differencing). Tustin keeps it stable for any dt.
    Floats, or arrays over landings (the batched controllers; ``cutoff_hz`` a float or an array) alike.
    """

    def __init__(self, cutoff_hz: Any) -> None:
        self._w = 2.0 * math.pi * cutoff_hz
        self._coefficients: dict[float, tuple[Any, ...]] = {}
        self.reset(0.0)

    def reset(self, x0: Any) -> None:
        self._x = x0
        self._v = x0
        self._r = _zero_like(x0)

    def _tustin(self, dt_s: float) -> tuple[Any, ...]:
        """The Tustin coefficients of period dt_s, computed once per distinct period (the periods of a landing,
        successive differences of its step times, take a handful of values that differ in the last bits)."""
        coefficients = self._coefficients.get(dt_s)
        if coefficients is None:
            if len(self._coefficients) > 64:
                self._coefficients.clear()
            w, half = self._w, 0.5 * dt_s
            d = 2.0 * BUTTERWORTH_DAMPING * w
            coefficients = (half, 1.0 - half * d, half * w * w, 1.0 + half * d, 1.0 + half * d + half * half * w * w)
            self._coefficients[dt_s] = coefficients
        return coefficients

    def update(self, x: Any, dt_s: float) -> tuple[Any, Any]:
        if dt_s > 0.0:
            # (I - A dt/2) s_k = (I + A dt/2) s_{k-1} + B dt/2 (x_{k-1} + x_k)
            # with A = [[0, 1], [-w^2, -d]], B = [0, w^2], s = (v, r)
            half, decay, gain, grow, det = self._tustin(dt_s)
            rhs_v = self._v + half * self._r
            rhs_r = decay * self._r - gain * (self._v - self._x - x)
            self._v = (grow * rhs_v + half * rhs_r) / det
            self._r = (rhs_r - gain * rhs_v) / det
            self._x = x
        return self._v, self._r


def make_filter(kind: str, cutoff_hz: float) -> DerivativeFilter:
    """The estimator named by the ``derivative`` setting."""
    return Butterworth2(cutoff_hz) if kind == "butterworth2" else FiniteDifference()
