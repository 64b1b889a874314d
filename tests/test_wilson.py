"""Wilson score interval: published values (Newcombe 1998, Table I, method 3) and the defining quadratic."""

from __future__ import annotations

import math

import pytest

from slopeland.verification.campaign.wilson import Z_95, wilson_interval

NEWCOMBE = [  # (successes, trials, lower, upper), Newcombe, Stat. Med. 17:857-872 (1998), Table I
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718),
    (29, 29, 0.8830, 1.0),
]


@pytest.mark.parametrize(("k", "n", "lo", "hi"), NEWCOMBE, ids=[f"{k}of{n}" for k, n, *_ in NEWCOMBE])
def test_published_values(k, n, lo, hi):
    low, high = wilson_interval(k, n)
    assert low == pytest.approx(lo, abs=5e-5)
    assert high == pytest.approx(hi, abs=5e-5)


@pytest.mark.parametrize(("k", "n"), [(1, 10), (5, 10), (37, 50), (999, 1000), (3, 7)], ids=str)
def test_bounds_are_the_roots_of_the_score_quadratic(k, n):
    # Wilson's interval is {p : (k/n - p)^2 = z^2 p (1 - p) / n}; solve that quadratic directly
    p_hat, z2 = k / n, Z_95**2
    a, b, c = 1 + z2 / n, -(2 * p_hat + z2 / n), p_hat**2
    disc = math.sqrt(b * b - 4 * a * c)
    roots = ((-b - disc) / (2 * a), (-b + disc) / (2 * a))
    assert wilson_interval(k, n) == pytest.approx(roots, rel=1e-12)


def test_z_is_the_two_sided_95_percent_quantile():
    assert abs(Z_95 - 1.959963984540054) < 1e-15


def test_no_trials_gives_the_whole_unit_interval():
    assert wilson_interval(0, 0) == (0.0, 1.0)


@pytest.mark.parametrize(("k", "n"), [(-1, 5), (6, 5), (0, -1)], ids=str)
def test_invalid_counts_raise(k, n):
    with pytest.raises(ValueError, match="successes <= trials"):
        wilson_interval(k, n)
