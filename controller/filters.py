"""Output-derivative estimators; the INDI runs the same estimator on its modelled inputs (synchronisation).

Each estimator maps a sampled signal x_k to (x_f, xdot_f): a filtered value and a derivative estimate.
``update(x, dt_s)`` advances by the elapsed time dt_s since the previous sample (dt_s = 0: no new information,
the last estimate is returned). Over many landings (the batched controllers: samples and state are arrays whose
last axis runs over the landings) dt_s may be an array too, a period per landing, and :meth:`reset_where`
starts some landings afresh while the others go on.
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

    def tune(self, cutoff_hz: Any) -> None:
        """Nothing to tune (the same call as :meth:`Butterworth2.tune`)."""

    def reset(self, x0: Any) -> None:
        self._x = x0
        self._rate = _zero_like(x0)

    def reset_where(self, starting: np.ndarray, x0: np.ndarray) -> None:
        """Start the landings ``starting`` (a mask over the last axis) at rest at their ``x0``."""
        self._x = np.where(starting, x0, self._x)
        self._rate = np.where(starting, 0.0, self._rate)

    def update(self, x: Any, dt_s: Any) -> tuple[Any, Any]:
        if isinstance(dt_s, np.ndarray):  # a period per landing (0: that landing's step at its reset)
            moving = dt_s > 0.0
            with np.errstate(divide="ignore", invalid="ignore"):
                rate = (x - self._x) / dt_s
            self._rate = np.where(moving, rate, self._rate)
            self._x = np.where(moving, x, self._x)
        elif dt_s > 0.0:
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
        self.tune(cutoff_hz)
        self.reset(0.0)

    def tune(self, cutoff_hz: Any) -> None:
        """Set the cut-off frequency [Hz] (an array: one per landing); the state is kept."""
        self._w = 2.0 * math.pi * cutoff_hz
        self._coefficients: dict[float, tuple[Any, ...]] = {}

    def reset(self, x0: Any) -> None:
        self._x = x0
        self._v = x0
        self._r = _zero_like(x0)

    def reset_where(self, starting: np.ndarray, x0: np.ndarray) -> None:
        """Start the landings ``starting`` (a mask over the last axis) at rest at their ``x0``."""
        self._x = np.where(starting, x0, self._x)
        self._v = np.where(starting, x0, self._v)
        self._r = np.where(starting, 0.0, self._r)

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

    def update(self, x: Any, dt_s: Any) -> tuple[Any, Any]:
        if isinstance(dt_s, np.ndarray):  # a period per landing: its coefficients, not cached
            w, half = self._w, 0.5 * dt_s
            d = 2.0 * BUTTERWORTH_DAMPING * w
            decay, gain, grow, det = 1.0 - half * d, half * w * w, 1.0 + half * d, 1.0 + half * d + half * half * w * w
            moving = dt_s > 0.0  # (0: that landing's step at its reset, which keeps its state)
        elif dt_s > 0.0:
            half, decay, gain, grow, det = self._tustin(dt_s)
            moving = None
        else:
            return self._v, self._r
        # (I - A dt/2) s_k = (I + A dt/2) s_{k-1} + B dt/2 (x_{k-1} + x_k)
        # with A = [[0, 1], [-w^2, -d]], B = [0, w^2], s = (v, r)
        rhs_v = self._v + half * self._r
        rhs_r = decay * self._r - gain * (self._v - self._x - x)
        v, r = (grow * rhs_v + half * rhs_r) / det, (rhs_r - gain * rhs_v) / det
        if moving is None or moving.all():
            self._v, self._r, self._x = v, r, x
        else:
            self._v, self._r = np.where(moving, v, self._v), np.where(moving, r, self._r)
            self._x = np.where(moving, x, self._x)
        return self._v, self._r


def make_filter(kind: str, cutoff_hz: float) -> DerivativeFilter:
    """The estimator named by the ``derivative`` setting."""
    return Butterworth2(cutoff_hz) if kind == "butterworth2" else FiniteDifference()
