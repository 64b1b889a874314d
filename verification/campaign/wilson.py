"""Wilson score interval for a binomial proportion (pass rates of a Monte Carlo campaign).

For k successes in n trials and the two-sided normal quantile z, the Wilson interval is the set of p with
``(k/n - p)^2 <= z^2 p (1 - p) / n``; its bounds are the two roots of that quadratic::

    centre = (p_hat + z^2 / (2n)) / (1 + z^2 / n)
    half   = z / (1 + z^2 / n) * sqrt(p_hat (1 - p_hat) / n + z^2 / (4 n^2))

Unlike the normal (Wald) interval it stays inside [0, 1] and does not collapse to a point at 0/n or n/n
(E. B. Wilson, JASA 22, 1927; recommended by Newcombe, Stat. Med. 17, 1998, and Brown, Cai & DasGupta, 2001).
"""

from __future__ import annotations

import math
from statistics import NormalDist

__all__ = ["Z_95", "wilson_interval"]

Z_95 = NormalDist().inv_cdf(0.975)
"""Two-sided 95 % normal quantile, 1.959963984540054."""


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval ``(low, high)`` of ``successes`` out of ``trials``; ``(0.0, 1.0)`` when trials = 0."""
    if isinstance(successes, bool) or isinstance(trials, bool):
        raise TypeError("successes and trials must be integers")
    if trials < 0 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials (got {successes} of {trials})")
    if not z > 0.0:
        raise ValueError(f"z must be > 0 (got {z})")
    if trials == 0:
        return 0.0, 1.0
    n = float(trials)
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high
