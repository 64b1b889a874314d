"""The contract's physics and camera geometry as the runner models them: one step of free flight, `eq:height`.

Used only where a plant's own row after the step cannot be believed: a plant that stops at its own ground
contact (holds its position, zeroes its velocities) reports a post-contact state there, so the touchdown
instant and state are located on this prediction instead (:mod:`.touchdown`, contact cases (c) and (d) of
docs/plant.md). The model is the contract's (docs/plant.md, Physics): `eq:dynamics`
Ÿ = -(u1/m) sin φ, Z̈ = (u1/m) cos φ - g, φ̈ = u2/Ixx with the command held over the step, saturated to
[0, u1_max] and [-u2_max, u2_max] and passed through the first-order lags tau_u1, tau_u2 (0 = ideal), started
at the applied values of the last free row. It is integrated by classical RK4 on :data:`SUBSTEPS` uniform
sub-steps (dense output), each sub-step interpolated by cubic Hermite with the model's own derivatives.
:func:`camera_geometry` is the exact `eq:height` geometry the runner computes for plants without geometry
outputs (and for predicted states).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

SUBSTEPS = 20
"""RK4 sub-steps of one communication step (10 ms steps: 0.5 ms each, local error ~1e-13)."""

State = tuple[float, float, float, float, float, float, float, float]
"""(Y, Z, phi, vY, vZ, omega, u1_applied, u2_applied) in contract units."""


def camera_geometry(states: Sequence[Any], alpha: Any, b_c: Any, xp: Any = math) -> tuple[Any, ...]:
    """Exact `eq:height` geometry and ideal divergences of the states (Y, Z, phi, vY, vZ, omega):
    (h, h_L, h_R, hdot, hdot_L, hdot_R, div_L, div_R, ventral). One row (floats, ``xp`` = :mod:`math`) or the
    rows of a batch (arrays over the landings, ``xp`` = :mod:`numpy`)."""
    Y, Z, phi, vY, vZ, omega = states[:6]
    ta = xp.tan(alpha)
    h = Z - Y * ta
    dh = b_c * xp.sin(phi) - b_c * xp.cos(phi) * ta
    h_L, h_R = h - dh, h + dh
    hdot = vZ - vY * ta
    dhdot = b_c * omega * xp.cos(phi - alpha) / xp.cos(alpha)
    hdot_L, hdot_R = hdot - dhdot, hdot + dhdot
    return h, h_L, h_R, hdot, hdot_L, hdot_R, hdot_L / h_L, hdot_R / h_R, vY / h


@dataclass(frozen=True)
class FreeFlight:
    """The contract physics with one set of parameter values (SI); :meth:`trajectory` predicts one step."""

    m: float
    Ixx: float
    g: float
    u1_max: float
    u2_max: float
    tau_u1: float
    tau_u2: float

    @classmethod
    def of(cls, parameters: Mapping[str, float]) -> FreeFlight:
        """The model of these contract parameter values (the plant's flown values, else the scenario's)."""
        return cls(*(float(parameters[n]) for n in ("m", "Ixx", "g", "u1_max", "u2_max", "tau_u1", "tau_u2")))

    def rates(self, x: Sequence[float], u1: float, u2: float) -> State:
        """d/dt of the state ``x`` under the saturated commands ``u1``, ``u2`` (`eq:dynamics` with the lags)."""
        _, _, phi, vY, vZ, omega, u1a, u2a = x
        du1 = (u1 - u1a) / self.tau_u1 if self.tau_u1 > 0 else 0.0
        du2 = (u2 - u2a) / self.tau_u2 if self.tau_u2 > 0 else 0.0
        thrust = u1a / self.m
        return vY, vZ, omega, -thrust * math.sin(phi), thrust * math.cos(phi) - self.g, u2a / self.Ixx, du1, du2

    def saturated(self, u1: float, u2: float) -> tuple[float, float]:
        """The commands as the actuators take them: 0 <= u1 <= u1_max, |u2| <= u2_max."""
        return min(max(u1, 0.0), self.u1_max), min(max(u2, -self.u2_max), self.u2_max)

    def trajectory(self, x0: Sequence[float], u1: float, u2: float, dt_s: float) -> list[State]:
        """The states at fractions k / SUBSTEPS (k = 0..SUBSTEPS) of a step of ``dt_s`` from ``x0`` (state with
        the applied values; with ideal actuators they are replaced by the saturated commands at once)."""
        u1, u2 = self.saturated(u1, u2)
        x = (*x0[:6], x0[6] if self.tau_u1 > 0 else u1, x0[7] if self.tau_u2 > 0 else u2)
        h = dt_s / SUBSTEPS
        out = [tuple(x)]
        for _ in range(SUBSTEPS):
            k1 = self.rates(x, u1, u2)
            k2 = self.rates([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)], u1, u2)
            k3 = self.rates([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)], u1, u2)
            k4 = self.rates([a + h * b for a, b in zip(x, k3, strict=True)], u1, u2)
            x = tuple(a + h / 6.0 * (p + 2 * q + 2 * r + w) for a, p, q, r, w in zip(x, k1, k2, k3, k4, strict=True))
            out.append(x)
        return out

    def between(self, xa: Sequence[float], xb: Sequence[float], u1: float, u2: float, h_s: float,
                s: float) -> State:  # fmt: skip
        """The state at fraction ``s`` of one sub-step of ``h_s`` from ``xa`` to ``xb``: cubic Hermite with the
        model's derivatives at both ends."""
        u1, u2 = self.saturated(u1, u2)
        da, db = self.rates(xa, u1, u2), self.rates(xb, u1, u2)
        h00, h10 = (1 + 2 * s) * (1 - s) ** 2, s * (1 - s) ** 2
        h01, h11 = s * s * (3 - 2 * s), s * s * (s - 1)
        ends = zip(xa, xb, da, db, strict=True)
        return tuple(h00 * a + h10 * h_s * p + h01 * b + h11 * h_s * q for a, b, p, q in ends)
