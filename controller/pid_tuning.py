"""Reproducible tuning of the PID baseline with python-control (``slopeland controller tune-pid``).

Method (MIGO, M-constrained integral gain optimisation, Astrom & Hagglund): for each loop, maximise the
integral gain ki subject to a sensitivity peak Ms <= ``ms_max`` at every height of the flight envelope, where
the loop is the PID (derivative through the controller's Butterworth filter) times the plant linearised at
that height times a half-sample Pade delay (zero-order hold at the control rate).

Linearised plants around the constant-divergence descent y1 = theta*, phi = alpha, omega = 0 (level terrain
for thrust; the aligned attitude for roll), states as deviations:

- thrust: x = (y1, h), y1' = -2 theta* y1 - (theta*^2/h) h + u1/(m h), h' = h_op y1 + theta* h (from
  y1' = h''/h - y1^2, `eq:div_derivation`); its unstable pole at 0.32 rad/s (theta* = -0.2) does not depend
  on h while the gain scales with 1/h, so one PID must cover a 100:1 gain range;
- roll: x = (phi, omega), y2 = (2 b_c/h) (omega - theta* phi), omega' = u2/Ixx (from `eq:observation` with
  `eq:height`), a double integrator with a zero at theta*.

Gains are rounded to 3 significant digits; :class:`~slopeland.controller.config.PidConfig` defaults are
exactly the output of :func:`tune_pid` with its defaults (a test checks they agree).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
from scipy.optimize import minimize

from .config import PidConfig

THRUST_HEIGHTS_M = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0)
ROLL_HEIGHTS_M = (0.1, 0.2, 0.5, 1.0, 2.0)


@dataclass(frozen=True)
class LoopTuning:
    """Gains of one loop and its margins per envelope height."""

    name: str
    kp: float
    ki: float
    kd: float
    heights_m: tuple[float, ...]
    gain_margin: tuple[float, ...]
    phase_margin_deg: tuple[float, ...]
    crossover_rad_s: tuple[float, ...]
    ms: tuple[float, ...]


def thrust_plant(h_m: float, setpoint_per_s: float, m_kg: float) -> ct.StateSpace:
    """u1 [N] -> y1 [1/s] linearised at height h_m on the constant-divergence descent."""
    th = setpoint_per_s
    a = [[-2.0 * th, -(th**2) / h_m], [h_m, th]]
    return ct.ss(a, [[1.0 / (m_kg * h_m)], [0.0]], [[1.0, 0.0]], [[0.0]])


def roll_plant(h_m: float, setpoint_per_s: float, Ixx_kgm2: float, b_c_m: float) -> ct.StateSpace:
    """u2 [N.m] -> y2 [1/s] linearised at height h_m around the aligned attitude."""
    c = [[-2.0 * b_c_m * setpoint_per_s / h_m, 2.0 * b_c_m / h_m]]
    return ct.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0 / Ixx_kgm2]], c, [[0.0]])


def pid_tf(kp: float, ki: float, kd: float, cutoff_hz: float) -> ct.TransferFunction:
    """kp + ki/s + kd s B(s), B the controller's 2nd-order Butterworth derivative filter."""
    w = 2.0 * math.pi * cutoff_hz
    butter = [1.0, math.sqrt(2.0) * w, w * w]
    num = np.polyadd(np.polymul([kp, ki], butter), [kd * w * w, 0.0, 0.0])
    return ct.tf(num, np.polymul([1.0, 0.0], butter))


def _round3(x: float) -> float:
    """3 significant digits; gains below 1e-6 (the optimiser driving a term to zero) become 0."""
    return 0.0 if abs(x) < 1e-6 else float(f"{x:.3g}")


def _migo(
    name: str,
    plants: list[ct.TransferFunction],
    heights: tuple[float, ...],
    x0: tuple[float, float, float],
    *,
    cutoff_hz: float,
    ms_max: float,
) -> LoopTuning:
    """Maximise ki s.t. Ms <= ms_max and closed-loop stability at every height (Nelder-Mead on log gains)."""
    w = np.logspace(-3, 3, 400)
    responses = [np.asarray(p(1j * w)).ravel() for p in plants]
    polys = [(np.asarray(p.num[0][0], float), np.asarray(p.den[0][0], float)) for p in plants]

    def controller_poly(kp: float, ki: float, kd: float) -> tuple[np.ndarray, np.ndarray]:
        c = pid_tf(kp, ki, kd, cutoff_hz)
        return np.asarray(c.num[0][0], float), np.asarray(c.den[0][0], float)

    def cost(log_gains: np.ndarray) -> float:
        kp, ki, kd = np.exp(log_gains)
        c_num, c_den = controller_poly(kp, ki, kd)
        c_resp = np.polyval(c_num, 1j * w) / np.polyval(c_den, 1j * w)
        penalty = 0.0
        for resp, (p_num, p_den) in zip(responses, polys, strict=True):
            char = np.polyadd(np.polymul(c_den, p_den), np.polymul(c_num, p_num))
            unstable = max(0.0, float(np.max(np.roots(char).real)) + 1e-3)
            ms = float(np.max(np.abs(1.0 / (1.0 + c_resp * resp))))
            penalty += 1e3 * unstable + 1e2 * max(0.0, ms - ms_max) ** 2
        return -math.log(ki) + penalty

    result = minimize(cost, np.log(x0), method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-6})
    kp, ki, kd = (_round3(g) for g in np.exp(result.x))
    margins = [ct.stability_margins(pid_tf(kp, ki, kd, cutoff_hz) * p) for p in plants]
    loops = [ct.feedback(pid_tf(kp, ki, kd, cutoff_hz) * p, 1) for p in plants]
    ms = [float(np.max(np.abs(1.0 - np.asarray(cl(1j * w)).ravel()))) for cl in loops]
    return LoopTuning(
        name,
        kp,
        ki,
        kd,
        heights,
        tuple(float(mg[0]) for mg in margins),
        tuple(float(mg[1]) for mg in margins),
        tuple(float(mg[4]) for mg in margins),
        tuple(ms),
    )


def tune_pid(
    setpoint_per_s: float = -0.2,
    step_s: float = 0.01,
    ms_max: float = 1.6,
    config: PidConfig | None = None,
) -> tuple[dict[str, float], list[LoopTuning]]:
    """PID gains (as PidConfig keys) and per-loop margins, by MIGO over the height envelopes.

    ``config`` supplies the model (m, Ixx, b_c) and the derivative cutoff (default: PidConfig defaults).
    """
    cfg = config or PidConfig()
    delay = ct.tf(*ct.pade(step_s / 2.0, 1))
    thrust = [ct.tf(thrust_plant(h, setpoint_per_s, cfg.m_kg)) * delay for h in THRUST_HEIGHTS_M]
    roll = [ct.tf(roll_plant(h, setpoint_per_s, cfg.Ixx_kgm2, cfg.b_c_m)) * delay for h in ROLL_HEIGHTS_M]
    kw = {"cutoff_hz": cfg.derivative_cutoff_hz, "ms_max": ms_max}
    loop1 = _migo("thrust (y1 -> u1)", thrust, THRUST_HEIGHTS_M, (4.0, 1.0, 0.1), **kw)
    loop2 = _migo("roll (y2 -> u2)", roll, ROLL_HEIGHTS_M, (0.02, 0.001, 0.001), **kw)
    gains = {
        "kp1_Ns": loop1.kp,
        "ki1_N": loop1.ki,
        "kd1_Ns2": loop1.kd,
        "kp2_Nms": loop2.kp,
        "ki2_Nm": loop2.ki,
        "kd2_Nms2": loop2.kd,
    }
    return gains, [loop1, loop2]


def tuning_report() -> str:
    """Human-readable result of :func:`tune_pid` with its defaults (the CLI's ``controller tune-pid``)."""
    gains, loops = tune_pid()
    lines = ["PID baseline tuning (MIGO: max ki s.t. Ms <= 1.6 over the height envelope, python-control)"]
    for loop in loops:
        lines.append(f"{loop.name}: kp = {loop.kp:g}, ki = {loop.ki:g}, kd = {loop.kd:g}")
        lines.append("   h [m]    GM [-]   PM [deg]  wc [rad/s]  Ms [-]")
        for row in zip(
            loop.heights_m,
            loop.gain_margin,
            loop.phase_margin_deg,
            loop.crossover_rad_s,
            loop.ms,
            strict=True,
        ):
            lines.append("  {:6.2f}  {:8.2f}  {:8.1f}  {:10.2f}  {:6.2f}".format(*row))
    lines.append(
        "GM < 1 is a lower gain margin: the linearised thrust loop is open-loop unstable (a saddle of the divergence"
        " dynamics) and the roll loop a double integrator, so reducing the gain by that factor destabilises them;"
        " Ms <= 1.6 bounds both directions."
    )
    lines.append("PidConfig keys: " + ", ".join(f"{k} = {v:g}" for k, v in gains.items()))
    return "\n".join(lines)
