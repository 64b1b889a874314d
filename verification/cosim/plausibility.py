"""Runtime plausibility of a plant on every landing, checked on the finished trace (vectorised, microseconds).

Two contract invariants a conformant plant cannot break (docs/plant.md, "Checked on every landing"):

- a ``contact`` flag is raised only with a foot within :data:`CONTACT_TOLERANCE_M` of the terrain;
- before contact, every step of the positions agrees with the trapezoid integral of their rates:
  |ΔY - (vY_k + vY_k+1) H / 2| <= 1e-3 m + 1 % (same for Z and phi, 1e-3 rad), where 1 % is of the larger of
  the two (a rate in other units than its position, or a state that jumps, breaks it).

A landing that breaks one ends as ERR with ``plant contract violated: ...``, never as a verdict.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

CONTACT_TOLERANCE_M = 0.01
"""Largest height of the lower foot above the terrain at which a plant may report contact [m]."""
STEP_ABS, STEP_REL = 1e-3, 0.01
"""A step passes when |Δx - trapezoid| <= STEP_ABS (m or rad) + STEP_REL x max(|Δx|, |trapezoid|)."""
KINEMATIC_PAIRS = (("Y", "vY", "m"), ("Z", "vZ", "m"), ("phi", "omega", "rad"))
"""(position, its rate, unit) pairs whose steps are checked."""


def contact_violation(flag_gap_m: float | None, t_s: float) -> str | None:
    """Why a contact flag raised with the lower foot ``flag_gap_m`` above the terrain breaks the contract."""
    if flag_gap_m is None or not flag_gap_m > CONTACT_TOLERANCE_M:
        return None
    return (f"contact flag raised at t = {t_s:.4g} s with both feet clear of the terrain (the lower foot "
            f"{flag_gap_m:.4g} m above it, more than {CONTACT_TOLERANCE_M:g} m)")  # fmt: skip


def step_violation(columns: Mapping[str, np.ndarray], step_s: float, rows: int) -> str | None:
    """The first step among the first ``rows`` rows whose position change disagrees with the trapezoid integral
    of its rate (non-finite steps are left to the runner's own stop), or None."""
    t = columns["t"][:rows]
    for x, v, unit in KINEMATIC_PAIRS:
        pos, rate = columns[x][:rows], columns[v][:rows]
        change = np.diff(pos)
        integral = 0.5 * step_s * (rate[:-1] + rate[1:])
        with np.errstate(invalid="ignore"):
            bad = np.abs(change - integral) > STEP_ABS + STEP_REL * np.maximum(np.abs(change), np.abs(integral))
        if bad.any():
            k = int(np.argmax(bad))
            return (f"{x} changes by {change[k]:.6g} {unit} from t = {t[k]:.4g} to {t[k + 1]:.4g} s while {v} "
                    f"integrates to {integral[k]:.6g} {unit} (more than {STEP_ABS:g} {unit} + "
                    f"{STEP_REL:.0%} apart)")  # fmt: skip
    return None
