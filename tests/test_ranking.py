"""The worst-first order: not-evaluable failures first (earlier run end first), then ascending margins."""

from __future__ import annotations

import math

from slopeland.verification.monitors.ranking import worst_first_key


def test_not_evaluable_ranks_below_every_finite_margin() -> None:
    assert worst_first_key(None, 60.0) < worst_first_key(-1e300)
    assert worst_first_key(math.nan) < worst_first_key(-5.0)


def test_earlier_end_is_worse_and_unknown_end_is_worst() -> None:
    items = [(None, 50.0, 3), (None, 2.0, 9), (None, None, 7), (0.3, 10.0, 1), (-0.2, 10.0, 2)]
    order = sorted(items, key=lambda it: worst_first_key(*it))
    assert [it[2] for it in order] == [7, 9, 3, 2, 1]


def test_ties_break_by_index() -> None:
    assert worst_first_key(0.1, index=2) > worst_first_key(0.1, index=1)
    assert worst_first_key(None, 5.0, 4) > worst_first_key(None, 5.0, 0)
