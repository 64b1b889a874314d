"""The one worst-first order of verdicts: campaign worst cases, falsification objectives and reports use it.

Rule (documented in docs/campaigns.md and docs/falsification.md):

1. a failure without a margin (not evaluable: the event it needs never happened, the run left the envelope, a
   value was not finite) ranks worse than every finite margin;
2. among those, the run that ended earlier ranks worse (it failed sooner; an unknown end ranks first);
3. otherwise the smaller margin ranks worse;
4. ties by scenario index (smaller first), so the order is total and the same on every machine.
"""

from __future__ import annotations

import math

__all__ = ["worst_first_key"]


def worst_first_key(margin: float | None, end_s: float | None = None, index: int = 0) -> tuple[int, float, int]:
    """Sort key putting the worst verdict first: ``sorted(items, key=...)`` lists the worst at the front."""
    if margin is None or not math.isfinite(margin):
        return (0, -math.inf if end_s is None else float(end_s), index)
    return (1, float(margin), index)
