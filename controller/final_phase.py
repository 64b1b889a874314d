"""The final touchdown manoeuvre of ``indi-soft``: a timed bang-bang roll to the slope, pre-compensated laterally.

In the final phase the vehicle descends at a constant world vertical speed v_f, so its thrust balances gravity:
u1 cos(phi) = m g and the lateral acceleration is Yddot = -g tan(phi) (`eq:dynamics`). The manoeuvre, planned
once from the slope alpha and the controller's model, is (times relative to the roll start):

1. build (the last ``build_s`` before the roll): a constant uphill acceleration a_b = v_s/build_s (tilt
   phi_s = -atan(a_b/g)) brings the lateral speed to v_s;
2. roll: a bang-bang rotation from phi_s to alpha at the angular acceleration a_r = u2_roll/Ixx, duration
   T_r = 2 sqrt(|alpha - phi_s|/a_r) (half accelerating, half decelerating);
3. hold phi = alpha for ``hold_s`` until contact.

v_s = int_0^{T_r} g tan(phi(t)) dt + g tan(alpha) hold_s cancels the downhill push of the roll and the hold
(g tan(alpha) at hover thrust), so the lateral speed is 0 at contact; the roll starts at the lateral position
Y_s = -dY (dY = int v(t) dt over roll and hold), so the drift at contact is 0. The body height at the roll start
follows from the descent and the uphill motion (h = Z - Y tan(alpha), `eq:height`):
h_s = h_contact + v_f (T_r + hold_s) + tan(alpha) dY; ``hold_s`` grows when needed so that the lower foot stays
``clearance_m`` above the terrain during the roll (its gap is b_c |sin(alpha - phi)|/cos(alpha)).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

_SAMPLES = 64  # trapezoid intervals over the roll and the hold (the plan is computed once per landing)


@dataclass(frozen=True)
class RollProfile:
    """Rest-to-rest bang-bang rotation from ``phi0_rad`` to ``phi1_rad`` at angular acceleration ``accel_rad_s2``."""

    phi0_rad: float
    phi1_rad: float
    accel_rad_s2: float

    @property
    def duration_s(self) -> float:
        """2 sqrt(|phi1 - phi0|/a)."""
        return 2.0 * math.sqrt(abs(self.phi1_rad - self.phi0_rad) / self.accel_rad_s2)

    def at(self, tau_s: float) -> tuple[float, float, float]:
        """(phi [rad], omega [rad/s], angular acceleration [rad/s^2]) at tau_s after the start."""
        delta = self.phi1_rad - self.phi0_rad
        a = math.copysign(self.accel_rad_s2, delta)
        T = self.duration_s
        if tau_s < 0.0:
            return self.phi0_rad, 0.0, 0.0
        if tau_s >= T:
            return self.phi1_rad, 0.0, 0.0
        if tau_s <= 0.5 * T:
            return self.phi0_rad + 0.5 * a * tau_s * tau_s, a * tau_s, a
        rest = T - tau_s
        return self.phi1_rad - 0.5 * a * rest * rest, a * rest, -a


def bang_bang_duration_s(delta_phi_rad: float, Ixx_kgm2: float, u2_Nm: float) -> float:
    """Time to rotate by delta_phi from rest to rest at the constant moment magnitude u2 (the profile's duration)."""
    return RollProfile(0.0, delta_phi_rad, u2_Nm / Ixx_kgm2).duration_s


@dataclass(frozen=True)
class TouchdownPlan:
    """The planned manoeuvre (see the module docstring); lateral values are relative to the contact point."""

    alpha_rad: float
    speed_mps: float  # v_f, world vertical descent speed
    build_s: float
    build_accel_mps2: float  # a_b (signed, uphill for alpha > 0)
    v_start_mps: float  # v_s, lateral speed at the roll start
    y_start_m: float  # Y_s = -dY, lateral position at the roll start relative to the contact point
    h_start_m: float  # h_s, body height at the roll start
    hold_s: float
    roll: RollProfile

    @property
    def z_start_m(self) -> float:
        """Altitude above the terrain point below the contact point at the roll start: h_s + Y_s tan(alpha)."""
        return self.h_start_m + self.y_start_m * math.tan(self.alpha_rad)

    def lateral_reference(self, t_go_s: float) -> tuple[float, float, float]:
        """(Y_ref [m], v_ref [m/s], a_ref [m/s^2]) t_go_s before the roll start: rest, then the build ramp."""
        a, T = self.build_accel_mps2, self.build_s
        y_rest = self.y_start_m - 0.5 * a * T * T
        if t_go_s >= T:
            return y_rest, 0.0, 0.0
        tau = T - max(t_go_s, 0.0)
        return y_rest + 0.5 * a * tau * tau, a * tau, a


def _rest_of_roll(
    roll: RollProfile,
    t0_s: float,
    n: int,
    g_mps2: float,
    v0_mps: float,
    samples: list[tuple[float, float, float]] | None = None,
) -> tuple[float, float]:
    """Trapezoid integral of Yddot = -g tan(phi_ref) from t0_s to the roll's end in n intervals: (v_end, dY).

    Appends (t, phi, y) at each node after t0_s to ``samples`` when given.
    """
    dt = max(roll.duration_s - t0_s, 0.0) / n
    v, y = v0_mps, 0.0
    a_prev = -g_mps2 * math.tan(roll.at(t0_s)[0])
    for i in range(1, n + 1):
        t = t0_s + i * dt
        phi = roll.at(t)[0]
        a = -g_mps2 * math.tan(phi)
        v_new = v + 0.5 * (a_prev + a) * dt
        y += 0.5 * (v + v_new) * dt
        v, a_prev = v_new, a
        if samples is not None:
            samples.append((t, phi, y))
    return v, y


def _roll_and_hold(
    roll: RollProfile, hold_s: float, g_mps2: float, v0_mps: float
) -> tuple[float, float, list[tuple[float, float, float]]]:
    """Integrate Yddot = -g tan(phi) over the roll then the hold: (v_end, y_end, samples).

    samples: (t, phi, y) at the trapezoid nodes of the roll, for the clearance check.
    """
    samples = [(0.0, roll.phi0_rad, 0.0)]
    v, y = _rest_of_roll(roll, 0.0, _SAMPLES, g_mps2, v0_mps, samples)
    a_hold = -g_mps2 * math.tan(roll.phi1_rad)
    y += v * hold_s + 0.5 * a_hold * hold_s * hold_s
    v += a_hold * hold_s
    return v, y, samples


def plan_touchdown(
    alpha_rad: float,
    *,
    speed_mps: float,
    g_mps2: float,
    roll_accel_rad_s2: float,
    build_s: float,
    hold_s: float,
    h_contact_m: float,
    b_c_m: float,
    clearance_m: float,
) -> TouchdownPlan:
    """Solve the manoeuvre for slope alpha: v_s (fixed point through phi_s), dY, h_s and the hold time."""
    ta, ca = math.tan(alpha_rad), math.cos(alpha_rad)
    hold = hold_s
    for _ in range(60):  # lengthen the hold until the lower foot clears the terrain during the roll
        v_s = 0.0
        for _ in range(30):  # v_s depends on phi_s through the roll, phi_s on v_s through the build tilt
            phi_s = -math.atan(v_s / build_s / g_mps2)
            roll = RollProfile(phi_s, alpha_rad, roll_accel_rad_s2)
            push = -_roll_and_hold(roll, hold, g_mps2, 0.0)[0]  # int g tan(phi) dt: the speed lost from rest
            if abs(push - v_s) < 1e-9:
                break
            v_s = push
        _, dy, samples = _roll_and_hold(roll, hold, g_mps2, v_s)
        T = roll.duration_s + hold
        h_s = h_contact_m + speed_mps * T + ta * dy
        # body height during the roll: h_s - v_f t - tan(alpha) y(t); lower foot gap b_c |sin(alpha - phi)|/cos
        margin = min(
            h_s - speed_mps * t - ta * y - h_contact_m - b_c_m * abs(math.sin(alpha_rad - phi)) / ca
            for t, phi, y in samples
        )
        if margin >= clearance_m:
            break
        hold += max(0.005, (clearance_m - margin) / max(speed_mps, 1e-3))
    return TouchdownPlan(
        alpha_rad=alpha_rad,
        speed_mps=speed_mps,
        build_s=build_s,
        build_accel_mps2=v_s / build_s,
        v_start_mps=v_s,
        y_start_m=-dy,
        h_start_m=h_s,
        hold_s=hold,
        roll=roll,
    )


planned_touchdown = functools.lru_cache(maxsize=4096)(plan_touchdown)
""":func:`plan_touchdown`, solved once per distinct slope and settings in a process (an iteration over integrals
of 64 intervals: about a millisecond; a landing plans at its start and again when its final phase starts, on
the same slope source, and a campaign's landings share their settings). The plan is frozen, so sharing it is
safe."""


def terminal_descent_speed(
    roll: RollProfile,
    tau_s: float,
    v_y_mps: float,
    *,
    g_mps2: float,
    height_to_go_m: float,
    hold_s: float,
    t_min_s: float,
) -> float:
    """World vertical descent speed [m/s, > 0] that brings the feet down when the lateral speed reaches 0.

    From tau_s into the roll, Yddot = -g tan(phi_ref) over the rest of the roll, then -g tan(alpha) until v = 0
    (t_h = v_end/(g tan(alpha)), limited to [0, hold_s + 0.3 s]; on level ground t_h is what is left of the
    planned hold). Over that time t* the body height closes by the descent and by the uphill motion (h = Z -
    Y tan(alpha)): height_to_go = v_z t* + tan(alpha) int v dt, so v_z = (height_to_go - tan(alpha) dY)/t*.
    """
    T_r = roll.duration_s
    alpha = roll.phi1_rad
    ta = math.tan(alpha)
    t = max(tau_s, 0.0)
    v, y = _rest_of_roll(roll, t, 16, g_mps2, v_y_mps)
    t_rest = max(T_r - t, 0.0)
    push = g_mps2 * ta
    hold_left = max(hold_s - max(t - T_r, 0.0), 0.0)
    t_h = v / push if abs(push) > 1e-9 else hold_left
    t_h = min(max(t_h, 0.0), hold_s + 0.3)
    y += v * t_h - 0.5 * push * t_h * t_h
    t_star = max(t_rest + t_h, t_min_s)
    return (height_to_go_m - ta * y) / t_star
