"""Controlled outputs and their control effectiveness (the controller's model, paper Sections 3.2-3.3)."""

from __future__ import annotations

import math
from typing import Any

from .base import Measurements


def divergence_outputs(div_L: Any, div_R: Any) -> tuple[Any, Any]:
    """(y1, y2): mean and difference of the local divergences (`eq:output`); floats or numpy arrays alike.

    The one place slopeland computes them: the controllers (:func:`outputs`) and the trace's derived columns.
    """
    return 0.5 * (div_R + div_L), div_R - div_L


def outputs(m: Measurements) -> tuple[float, float, float]:
    """(y1, y2, y3) [1/s]: mean and difference of the divergences (`eq:output`), ventral flow (`eq:y3`)."""
    y1, y2 = divergence_outputs(m.div_L, m.div_R)
    return y1, y2, m.ventral_flow


def thrust_factor(exact: bool, phi_rad: Any, alpha_rad: Any, xp: Any = math) -> Any:
    """Thrust factor d(h_cam_ddot)/d(u1/m): 1 + phi tan(alpha) (`eq:height_derivation_Right_dy`) or exact.

    The exact factor cos(phi - alpha)/cos(alpha) is the derivative of the exact camera heights (`eq:height`)
    instead of the small-angle ones (`eq:height_small`); it also multiplies the roll moment's effect b_c/Ixx.
    ``xp`` is the math of the arguments: :mod:`math` for floats, :mod:`numpy` for arrays over landings.
    """
    if exact:
        return xp.cos(phi_rad - alpha_rad) / xp.cos(alpha_rad)
    return 1.0 + phi_rad * xp.tan(alpha_rad)


def effectiveness(
    exact: bool, phi_rad: Any, alpha_rad: Any, h_m: Any, *, m_kg: Any, Ixx_kgm2: Any, b_c_m: Any, xp: Any = math
) -> tuple[Any, Any, Any]:
    """(g1, g2, g3): d(y1_dot)/du1 [1/(N.s^2)], d(y2_dot)/du2 [1/(N.m.s^2)], d(y3_dot)/du1 [1/(N.s^2)].

    g1 and g2 from `eq:y1_derivative` (b_c << h, so h_L ~ h_R ~ h = Z - Y*tan(alpha)), g3 from `eq:y3`.
    With ``exact`` the factor of :func:`thrust_factor` also scales g2 (the paper's small-angle g2 has 1).
    Floats (``xp`` = :mod:`math`) or arrays over landings (``xp`` = :mod:`numpy`) alike.
    """
    factor = thrust_factor(exact, phi_rad, alpha_rad, xp)
    g1 = factor / (m_kg * h_m)
    g2 = 2.0 * b_c_m * (factor if exact else 1.0) / (Ixx_kgm2 * h_m)
    g3 = -xp.sin(phi_rad) / (m_kg * h_m)
    return g1, g2, g3
