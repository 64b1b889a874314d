"""Touchdown for plants without a ``contact`` output: detected from the foot heights, located between steps.

Between the two communication points around the crossing, positions and heights are interpolated by cubic
Hermite with their rates (the other values linearly); the instant is where the interpolated lower foot meets
the terrain (bisection, the root being bracketed), and the row is replaced by the interpolated contact-instant
values (the vehicle rests where its foot touched).
"""

from __future__ import annotations

from collections.abc import Callable, MutableSequence, Sequence

from slopeland.verification.cosim.mapping import ROW_INDEX

#: (value, its time derivative) pairs of the contract row, interpolated by cubic Hermite around a touchdown
HERMITE_PAIRS = tuple(
    (ROW_INDEX[x], ROW_INDEX[dx])
    for x, dx in (("Y", "vY"), ("Z", "vZ"), ("phi", "omega"), ("h", "hdot"), ("h_L", "hdot_L"), ("h_R", "hdot_R"))
)
_I_L, _I_R = ROW_INDEX["h_L"], ROW_INDEX["h_R"]
_BISECTIONS = 60


def hermite_row(row0: Sequence[float], row1: Sequence[float], dt_s: float, s: float) -> list[float]:
    """The contract row at fraction ``s`` of a step of ``dt_s`` seconds: cubic Hermite where the rate is in the
    row (:data:`HERMITE_PAIRS`), linear for the rest."""
    row = [a + s * (b - a) for a, b in zip(row0, row1, strict=True)]
    h00, h10 = (1 + 2 * s) * (1 - s) ** 2, s * (1 - s) ** 2
    h01, h11 = s * s * (3 - 2 * s), s * s * (s - 1)
    for i, i_rate in HERMITE_PAIRS:
        row[i] = h00 * row0[i] + h10 * dt_s * row0[i_rate] + h01 * row1[i] + h11 * dt_s * row1[i_rate]
    return row


class TouchdownLocator:
    """Per run: :meth:`check` each row read; True from the first row whose lower foot is at the terrain.

    ``refill(row)`` recomputes, in place, the values the runner derives from the states (camera geometry of
    plants without divergence outputs), so an interpolated row stays consistent.
    """

    def __init__(self, refill: Callable[[list[float]], None] | None = None) -> None:
        self._refill = refill
        self.h_contact_m = 0.0
        self._prev: tuple[float, list[float]] | None = None
        self.t_contact: float | None = None

    def start(self, h_contact_m: float) -> None:
        """Begin a run with this camera-to-foot height [m]."""
        self.h_contact_m = h_contact_m
        self._prev = None
        self.t_contact = None

    def check(self, t: float, row: MutableSequence[float]) -> bool:
        """Whether the vehicle has touched down at ``t``; on the touchdown row, ``row`` becomes the contact row."""
        gap = min(row[_I_L], row[_I_R]) - self.h_contact_m
        if not gap <= 0.0:  # above the terrain, or NaN (non-finite outputs are the runner's stop, not a touchdown)
            self._prev = (t, list(row))
            return False
        if self._prev is None:  # on the ground from the start
            self.t_contact = t
            return True
        t0, row0 = self._prev
        row1 = list(row)
        frac = self._contact_fraction(row0, row1, t - t0)
        row[:] = self._interpolate(row0, row1, t - t0, frac)
        self.t_contact = t0 + frac * (t - t0)
        return True

    def _interpolate(self, row0: list[float], row1: list[float], dt_s: float, s: float) -> list[float]:
        row = hermite_row(row0, row1, dt_s, s)
        if self._refill is not None:
            self._refill(row)
        return row

    def _contact_fraction(self, row0: list[float], row1: list[float], dt_s: float) -> float:
        """Fraction of the step at which the interpolated lower foot reaches the terrain (gap(0) > 0 >= gap(1))."""
        lo, hi = 0.0, 1.0
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            row = self._interpolate(row0, row1, dt_s, mid)
            if min(row[_I_L], row[_I_R]) - self.h_contact_m > 0.0:
                lo = mid
            else:
                hi = mid
        return hi
