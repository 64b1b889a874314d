"""The search method ``nelder-mead``: the ``portfolio``'s Sobol start, then local polish by Nelder-Mead
(``scipy.optimize.minimize``, bounded to the unit box, adaptive coefficients) from the best points, restarted
when a polish converges (docs/falsification.md).

Nelder-Mead asks one candidate at a time (after its first simplex of d + 1), so each generation is one landing:
a polish for a failure region that the start has come near, not a global search. Each polish starts from the
best candidate away from earlier polishes (the ``portfolio``'s rule) with a simplex of :data:`SIMPLEX` of the box
along each axis (towards the box's inside at a face), and ends at ``xatol`` :data:`XATOL` or when the spread of
its simplex's objectives is below :data:`IMPROVE` of the spread seen so far.
"""

from __future__ import annotations

import numpy as np

from ..options import OPTIMIZERS
from .optimisers import Evaluate, Starts
from .portfolio import IMPROVE, space_filling_start

__all__ = ["SIMPLEX", "XATOL", "run_nelder_mead"]

SIMPLEX: float = OPTIMIZERS["nelder-mead"].settings["simplex"]
"""The first simplex's edge along each axis (unit box; the registry's setting)."""
XATOL: float = OPTIMIZERS["nelder-mead"].settings["xatol"]
"""A polish ends when its simplex is this small (unit box; the registry's setting)."""


def run_nelder_mead(evaluate: Evaluate, d: int, rng: np.random.Generator, starts: Starts = None) -> None:
    """Search the unit box [0, 1]^d until ``evaluate`` raises (the budget is spent or a candidate falsified),
    ``starts`` flown first."""
    from scipy.optimize import minimize

    _, history = space_filling_start(evaluate, d, rng, starts)

    def one(x: np.ndarray) -> float:
        row = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)[None, :]
        value = evaluate(row)
        history.add(row, value)
        return value[0]

    while True:
        x0 = history.start()
        history.used.append(x0)
        towards_inside = np.where(x0 + SIMPLEX <= 1.0, SIMPLEX, -SIMPLEX)
        simplex = np.vstack([x0, x0 + np.diag(towards_inside)])
        result = minimize(one, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * d,
                          options={"initial_simplex": simplex, "xatol": XATOL, "fatol": IMPROVE * history.spread(),
                                   "adaptive": True, "maxiter": 10**9, "maxfev": 10**9})  # fmt: skip
        history.used.append(np.clip(result.x, 0.0, 1.0))
