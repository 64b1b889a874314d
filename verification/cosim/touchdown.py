"""Touchdown located by the runner: the instant and state at which the lower foot meets the terrain.

Never a touchdown value read from a post-contact state (docs/plant.md, contact cases):

- the step that holds the touchdown is the one from the last free-flight row to the row at which the plant
  raised its ``contact`` flag (case (c)), or at which the lower foot reached the terrain, or, within
  :data:`NEAR_TERRAIN_M` of it, at which the plant stopped flying (its own ground contact, case (d));
- when the row after the step continues free flight (the plant flew through the terrain: case (a)), positions
  and heights are interpolated between the two rows by cubic Hermite with their rates (the other values
  linearly) and the instant is where the interpolated lower foot meets the terrain (bisection);
- otherwise that row is a post-contact state (held position, zeroed velocities) and the instant and state are
  located on the runner's prediction of the step from the last free row (:mod:`.freeflight`).

A row continues free flight when each of its six states is within 1e-3 (m, rad, m/s, rad/s) plus 20 % of the
predicted change over the step of the prediction (the dynamic conformance rows allow 20 %, so a conformant
plant in free flight always passes; a plant that zeroed a velocity of more than about 1e-3 m/s never does).
"""

from __future__ import annotations

from collections.abc import Callable, MutableSequence, Sequence

from .freeflight import SUBSTEPS, FreeFlight, camera_geometry
from .mapping import GEOMETRY, ROW_INDEX, STATES

#: (value, its time derivative) pairs of the contract row, interpolated by cubic Hermite around a touchdown
HERMITE_PAIRS = tuple(
    (ROW_INDEX[x], ROW_INDEX[dx])
    for x, dx in (("Y", "vY"), ("Z", "vZ"), ("phi", "omega"), ("h", "hdot"), ("h_L", "hdot_L"), ("h_R", "hdot_R"))
)
_I_L, _I_R = ROW_INDEX["h_L"], ROW_INDEX["h_R"]
_STATE_IDX = tuple(ROW_INDEX[n] for n in (*STATES, "u1_applied", "u2_applied"))
_GEOMETRY_IDX = tuple(ROW_INDEX[n] for n in GEOMETRY)
_BISECTIONS = 60
NEAR_TERRAIN_M = 0.01
"""Within this height of the terrain a plant that stops flying is taken to have touched down (its own contact)."""
FREE_ABS, FREE_REL = 1e-3, 0.2
"""A row continues free flight when |state - predicted| <= FREE_ABS + FREE_REL x |predicted change|."""


def hermite_row(row0: Sequence[float], row1: Sequence[float], dt_s: float, s: float) -> list[float]:
    """The contract row at fraction ``s`` of a step of ``dt_s`` seconds: cubic Hermite where the rate is in the
    row (:data:`HERMITE_PAIRS`), linear for the rest."""
    row = [a + s * (b - a) for a, b in zip(row0, row1, strict=True)]
    h00, h10 = (1 + 2 * s) * (1 - s) ** 2, s * (1 - s) ** 2
    h01, h11 = s * s * (3 - 2 * s), s * s * (s - 1)
    for i, i_rate in HERMITE_PAIRS:
        row[i] = h00 * row0[i] + h10 * dt_s * row0[i_rate] + h01 * row1[i] + h11 * dt_s * row1[i_rate]
    return row


def foot_gap(row: Sequence[float], h_contact_m: float) -> float:
    """Height of the lower foot above the terrain [m] in a contract row (< 0: below it)."""
    return min(row[_I_L], row[_I_R]) - h_contact_m


def _bisect(gap: Callable[[float], float]) -> float:
    """The fraction in [0, 1] at which ``gap`` (> 0 at 0) first reaches 0 (1 when it does not)."""
    lo, hi = 0.0, 1.0
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if gap(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


class TouchdownLocator:
    """Per run: :meth:`check` (plants without ``contact``) or :meth:`remember` / :meth:`locate` (plants with a
    contact flag but no contact-instant values) on each row read; the touchdown row becomes the contact row.

    ``refill(row)`` recomputes, in place, the values the runner derives from the states (camera geometry of
    plants without divergence outputs), so an interpolated row stays consistent.
    """

    def __init__(self, refill: Callable[[list[float]], None] | None = None) -> None:
        self._refill = refill
        self.h_contact_m = 0.0
        self._model: FreeFlight | None = None
        self._terrain = (0.0, 0.0)
        self._prev: tuple[float, list[float]] | None = None
        self.t_contact: float | None = None
        self.predicted = False
        """The last touchdown was located on the prediction (the plant's row after it was a post-contact state)."""

    def start(self, h_contact_m: float, model: FreeFlight, alpha: float, b_c: float) -> None:
        """Begin a run with this camera-to-foot height [m], physics model and terrain (slope, camera offset)."""
        self.h_contact_m = h_contact_m
        self._model = model
        self._terrain = (alpha, b_c)
        self._prev = None
        self.t_contact = None
        self.predicted = False

    def remember(self, t: float, row: Sequence[float]) -> None:
        """``row`` (read at ``t``) is a free-flight row: the start of the next step."""
        self._prev = (t, list(row))

    def check(self, t: float, row: MutableSequence[float], u: tuple[float, float]) -> bool:
        """Whether the vehicle has touched down at ``t`` (``u``: the command over the step that ended there);
        on the touchdown row, ``row`` becomes the contact row."""
        gap = foot_gap(row, self.h_contact_m)
        if not gap <= NEAR_TERRAIN_M or (gap > 0.0 and not self._stopped(t, row, u)):
            self._prev = (t, list(row))  # above the terrain (or NaN: the runner's stop, not a touchdown)
            return False
        self.locate(t, row, u)
        return True

    def _stopped(self, t: float, row: Sequence[float], u: tuple[float, float]) -> bool:
        """``row`` is not the free flight predicted from the last free row (the plant stopped at its contact)."""
        if self._prev is None:
            return False
        t0, row0 = self._prev
        return not self._continues(row0, row, self._predict(row0, u, t - t0)[-1])

    def locate(self, t: float, row: MutableSequence[float], u: tuple[float, float]) -> None:
        """The step from the last free row to ``row`` (read at ``t``) holds the touchdown: set :attr:`t_contact`
        and make ``row`` the contact row (interpolated, or predicted when ``row`` is a post-contact state)."""
        if self._prev is None:  # on the ground from the start
            self.t_contact = t
            return
        t0, row0 = self._prev
        dt = t - t0
        states = self._predict(row0, u, dt)
        row1 = list(row)
        self.predicted = not self._continues(row0, row1, states[-1])
        if self.predicted:
            frac, row[:] = self._on_prediction(states, u, dt)
        else:
            frac = _bisect(lambda s: foot_gap(self._interpolate(row0, row1, dt, s), self.h_contact_m))
            row[:] = self._interpolate(row0, row1, dt, frac)
        self.t_contact = t0 + frac * dt

    def _predict(self, row0: Sequence[float], u: tuple[float, float], dt_s: float) -> list[tuple[float, ...]]:
        assert self._model is not None, "start() first"
        return self._model.trajectory([row0[i] for i in _STATE_IDX], u[0], u[1], dt_s)

    @staticmethod
    def _continues(row0: Sequence[float], row1: Sequence[float], predicted: Sequence[float]) -> bool:
        """``row1`` is the free flight predicted from ``row0`` (within FREE_ABS + FREE_REL x the change)."""
        return all(abs(row1[i] - predicted[k]) <= FREE_ABS + FREE_REL * abs(predicted[k] - row0[i])
                   for k, i in enumerate(_STATE_IDX[:6]))  # fmt: skip

    def _contact_row(self, x: Sequence[float]) -> list[float]:
        """The contract row of a predicted state: its states, the contract geometry and the applied inputs."""
        row = [0.0] * len(ROW_INDEX)
        for k, i in enumerate(_STATE_IDX):
            row[i] = x[k]
        for i, value in zip(_GEOMETRY_IDX, camera_geometry(x, *self._terrain), strict=True):
            row[i] = value
        return row

    def _on_prediction(self, states: list[tuple[float, ...]], u: tuple[float, float],
                       dt_s: float) -> tuple[float, list[float]]:  # fmt: skip
        """(fraction of the step, contact row) where the predicted lower foot meets the terrain (the end of the
        step when the prediction does not reach it)."""
        gaps = [foot_gap(self._contact_row(x), self.h_contact_m) for x in states]
        k = next((k for k, g in enumerate(gaps) if k and g <= 0.0), None)
        if k is None:
            return 1.0, self._contact_row(states[-1])
        h = dt_s / SUBSTEPS
        model = self._model

        def at(s: float) -> list[float]:
            return self._contact_row(model.between(states[k - 1], states[k], u[0], u[1], h, s))

        s = _bisect(lambda s: foot_gap(at(s), self.h_contact_m))
        return (k - 1 + s) / SUBSTEPS, at(s)

    def _interpolate(self, row0: list[float], row1: list[float], dt_s: float, s: float) -> list[float]:
        row = hermite_row(row0, row1, dt_s, s)
        if self._refill is not None:
            self._refill(row)
        return row
