"""The STL monitor against RTAMT's discrete-time offline monitor (independent oracle) and closed forms."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose
from python_calls import python_calls

from slopeland.errors import SpecError
from slopeland.verification.monitors.stl import MAX_NESTING, parse, sample_step

try:
    import rtamt
except ImportError:  # installed only on some platforms/Pythons (it fails to import on Python >= 3.12)
    rtamt = None
needs_rtamt = pytest.mark.skipif(rtamt is None, reason="rtamt (the independent STL oracle) is not installed here")

DT = 0.1
N = 240


def rtamt_robustness(formula: str, columns: dict[str, np.ndarray], dt: float = DT) -> np.ndarray:
    """RTAMT's robustness signal for ``formula`` (discrete time, offline, bounds in seconds)."""
    spec = rtamt.StlDiscreteTimeSpecification()
    names = sorted(parse(formula).signals)
    for name in names:
        spec.declare_var(name, "float")
    spec.set_sampling_period(dt, "s", 0.1)
    spec.spec = formula
    spec.parse()
    dataset = {"time": list(columns["t"])} | {name: list(columns[name]) for name in names}
    return np.array([value for _, value in spec.evaluate(dataset)])


def _random_columns() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    t = np.arange(N) * DT
    return {
        "t": t,
        "x": rng.normal(0.0, 1.0, N),
        "y": rng.normal(0.3, 0.8, N),
        "z": rng.uniform(0.5, 2.0, N),
    }


def _structured_columns() -> dict[str, np.ndarray]:
    t = np.arange(N) * DT
    return {
        "t": t,
        "x": np.sin(0.7 * t) + 0.3 * np.sign(np.sin(3.1 * t)),
        "y": np.where((t > 5.0) & (t < 9.0), 1.2, -0.4) + 0.1 * np.cos(t),
        "z": 1.0 + 0.5 * np.cos(0.3 * t),
    }


FORMULAS = [
    "x >= 0.5",
    "x <= y",
    "x < y",
    "x > 0.2",
    "x == y",
    "x !== y",
    "x >= -0.25",
    "abs(x - y) <= 0.3",
    "x + y * z >= 0.1",
    "x / z <= 0.5",
    "x - y - z <= 0.5",
    "x * y / z >= 0.2",
    "not (x >= 0)",
    "(x >= 0) and (y <= 0.5)",
    "(x >= 0) or (y <= 0.5)",
    "(x >= 0) implies (y <= 0.5)",
    "x >= 0 and y <= 0.5 or z >= 1.5",
    "x >= 0 or y <= 0.5 and z >= 1.5",
    "always (x >= -1.5)",
    "eventually (x >= 1)",
    "always[0:0.5] (x >= -0.5)",
    "eventually[0.2:0.7] (y >= 0.8)",
    "always[1:2] (x <= y)",
    "always[0:30] (x <= 2)",
    "eventually[25:30] (x >= 0)",
    "(x >= -0.5) until (y >= 0.8)",
    "(x >= -1) until[0.1:0.6] (y >= 0.8)",
    "(x >= -1) until[0:0.3] (y >= 0)",
    "(x >= -1.2) until[0.5:2] (y >= 1)",
    "not (x >= 0) until[0:1] (y >= 1)",
    "always ((x >= 0.5) implies eventually[0:0.5] (y <= 0))",
    "eventually[0:1] always[0:0.5] (abs(x) <= 0.8)",
    "not always[0.1:0.4] ((x >= 0) or (y >= z))",
    "always[0:3] ((x >= y) until[0:1] (z >= 1.2))",
    "always[0:500ms] (x >= -1)",
]


@needs_rtamt
@pytest.mark.parametrize("columns", [_random_columns(), _structured_columns()], ids=["random", "structured"])
@pytest.mark.parametrize("formula", FORMULAS)
def test_robustness_signal_matches_rtamt(formula: str, columns: dict[str, np.ndarray]) -> None:
    expected = rtamt_robustness(formula, columns)
    actual = parse(formula).evaluate(columns).robustness
    assert_allclose(actual, expected, rtol=1e-12, atol=1e-12)


@needs_rtamt
@pytest.mark.parametrize(
    ("ours", "theirs"),
    [("-x >= y", "0 - x >= y"), ("-(x + y) <= -0.5", "0 - (x + y) <= -0.5")],
    ids=["negate-signal", "negate-sum"],
)
def test_unary_minus_matches_rtamt_subtraction_from_zero(ours: str, theirs: str) -> None:
    columns = _random_columns()
    assert_allclose(parse(ours).evaluate(columns).robustness, rtamt_robustness(theirs, columns))


def _ramp(n: int = 51, dt: float = 0.1) -> dict[str, np.ndarray]:
    t = np.arange(n) * dt
    return {"t": t, "x": t.copy()}


def test_always_window_on_ramp_is_bound_minus_window_end() -> None:
    columns = _ramp()
    t = columns["t"]
    robustness = parse("always[0:1] (x <= 2)").evaluate(columns).robustness
    assert_allclose(robustness, 2.0 - np.minimum(t + 1.0, t[-1]))


def test_unbounded_eventually_on_ramp_is_final_value_minus_threshold() -> None:
    robustness = parse("eventually (x >= 3)").evaluate(_ramp()).robustness
    assert_allclose(robustness, np.full(51, 5.0 - 3.0))


def test_window_past_the_end_is_vacuous_for_always_and_false_for_eventually() -> None:
    columns = _ramp()
    always = parse("always[2:3] (x <= 0)").evaluate(columns).robustness
    eventually = parse("eventually[2:3] (x >= 0)").evaluate(columns).robustness
    assert always[-1] == np.inf and eventually[-1] == -np.inf
    assert_allclose(always[30], -5.0)  # truncated window [5.0, 5.0] s


def test_until_closed_form() -> None:
    t = np.arange(6) * 1.0
    columns = {"t": t, "a": np.array([3.0, 2.0, 1.0, 4.0, 5.0, 6.0]), "b": np.array([0, 0, 0, 7, 0, 0.0])}
    robustness = parse("(a >= 0) until[1:3] (b >= 1)").evaluate(columns).robustness
    # from k = 0 the reach j = 3 needs a on samples 0..2 (min 1) and b[3] - 1 = 6
    assert robustness[0] == pytest.approx(1.0)
    assert robustness[3] == -1.0  # b[4..5] - 1 = -1 while a holds


def test_worst_sample_of_always_is_the_spike() -> None:
    columns = _ramp()
    columns["x"] = np.where(np.isclose(columns["t"], 3.2), 9.0, 0.0)
    evaluation = parse("always ((x <= 1) and (x >= -1))").evaluate(columns)
    assert evaluation.robustness[0] == pytest.approx(-8.0)
    assert evaluation.worst_time(0) == pytest.approx(3.2)


def test_worst_sample_follows_nested_operators() -> None:
    columns = _ramp()
    t = columns["t"]
    columns["y"] = -np.abs(t - 1.7)
    evaluation = parse("eventually[0:4] (y >= 0.5)").evaluate(columns)
    assert evaluation.worst_time(0) == pytest.approx(1.7)  # best attempt of eventually = argmax
    columns["x"] = np.where(np.isclose(t, 0.5), 0.2, 1.0)  # the hold condition dips once
    columns["y"] = np.where(t >= 2.0, 2.0, -1.0)  # the goal is reached at 2.0 s
    evaluation = parse("(x >= 0) until (y >= 0)").evaluate(columns)
    assert evaluation.robustness[0] == pytest.approx(0.2) and evaluation.worst_time(0) == pytest.approx(0.5)
    evaluation = parse("(x >= 0) until (y >= 1.9)").evaluate(columns)
    assert evaluation.robustness[0] == pytest.approx(0.1) and evaluation.worst_time(0) == pytest.approx(2.0)


def test_sample_step_and_single_sample_trace() -> None:
    assert sample_step(np.arange(5) * 0.02) == pytest.approx(0.02)
    assert sample_step(np.array([1.0])) is None
    with pytest.raises(ValueError, match="not uniformly sampled"):
        sample_step(np.array([0.0, 0.1, 0.3]))
    one = {"t": np.array([0.0]), "x": np.array([2.0])}
    assert parse("always[0:1] (x >= 1)").evaluate(one).robustness[0] == 1.0
    assert parse("always[1:2] (x >= 1)").evaluate(one).robustness[0] == np.inf


def test_bound_not_multiple_of_step_raises() -> None:
    with pytest.raises(SpecError, match=r"bound 0.05 s is not a multiple of the sample step 0.1 s"):
        parse("always[0:0.05] (x >= 0)").evaluate(_ramp())


def test_unknown_signal_raises_with_name_and_position() -> None:
    with pytest.raises(SpecError, match=r"formula 'always \(vzz <= 1\)': unknown signal 'vzz' at position 8"):
        parse("always (vzz <= 1)").evaluate(_ramp())


def test_long_windows_are_vectorised() -> None:
    """2500-sample windows on 5000- and 20,000-sample traces: vectorised, not O(n*w) Python (a loop over the
    samples would add at least one Python call per sample; counted, not timed)."""
    formula = parse("always[0:5] ((x <= 3) until[0:5] (x >= 2)) and eventually[0:5] always (x <= 4)")

    def calls(n: int) -> int:
        columns = {"t": np.arange(n) * 0.002, "x": np.random.default_rng(1).normal(size=n)}
        formula.evaluate(columns)
        return python_calls(lambda: formula.evaluate(columns))

    assert calls(20_000) - calls(5000) < (20_000 - 5000) / 100


@pytest.mark.parametrize(
    ("formula", "message"),
    [
        ("x >= ", r"expected a number, signal name or '\(', got end of formula at end of formula"),
        ("(x >= 1", r"expected '\)', got end of formula"),
        ("x >= 1)", r"unexpected '\)' at position 6"),
        ("x >= 1 $ y", r"unexpected character '\$' at position 7"),
        ("x != 1", r"unknown operator '!=', write '!==' \(RTAMT's not-equal\) at position 2"),
        ("x = 1", r"write '=='"),
        ("always x", r"expected a formula \(e.g. 'x <= 1'\), got an arithmetic expression at position 7"),
        ("(x >= 1) and y", r"expected a formula .* at position 13"),
        ("(x >= 1) + 2 >= 0", r"expected an arithmetic expression, got a formula at position 0"),
        ("x >= y >= z", r"unexpected '>=' at position 7"),
        ("(a >= 0) implies (b >= 0) implies (c >= 0)", r"chained 'implies' is ambiguous"),
        ("(a >= 0) until (b >= 0) until (c >= 0)", r"chained 'until' is ambiguous"),
        ("x - y + z >= 0", r"'\+' after '-' is ambiguous .* at position 6"),
        ("x / y * z >= 0", r"'\*' after '/' is ambiguous"),
        ("always[2:1] (x >= 0)", r"empty time bounds \[2:1\] at position 6"),
        ("always[0 1] (x >= 0)", r"expected ':' in the time bounds"),
        ("always[0:y] (x >= 0)", r"expected a time bound in seconds, got 'y'"),
        ("once (x >= 0)", r"operator 'once' is not supported"),
        ("always (and >= 0)", r"got 'and' at position 8"),
    ],
)
def test_parse_errors_name_formula_and_position(formula: str, message: str) -> None:
    with pytest.raises(SpecError, match=rf"^formula '{re.escape(formula)}': .*{message}"):
        parse(formula)


def test_a_thousand_term_and_chain_parses_and_evaluates_without_recursion() -> None:
    columns = _random_columns()
    thresholds = np.linspace(-3.0, -1.0, 1000)
    text = " and ".join(f"x >= {c:.6f}" for c in thresholds)
    evaluation = parse(text).evaluate(columns)
    expected = np.min([columns["x"] - float(f"{c:.6f}") for c in thresholds], axis=0)  # min over the terms
    assert_allclose(evaluation.robustness, expected, rtol=0, atol=1e-12)
    k = int(np.argmin(columns["x"]))
    assert evaluation.worst_index(k) == k
    long_sum = parse(" + ".join(["x"] * 3000) + " >= 0").evaluate(columns).robustness
    assert_allclose(long_sum, 3000 * columns["x"], rtol=1e-12)


def test_nesting_to_the_limit_works_and_past_it_is_a_clear_error() -> None:
    columns = _random_columns()
    deep = "(" * MAX_NESTING + "x >= 0" + ")" * MAX_NESTING
    assert_allclose(parse(deep).evaluate(columns).robustness, columns["x"])
    prefix = "not " * MAX_NESTING + "(x >= 0)"  # the parenthesis is one level more: MAX_NESTING + 1
    with pytest.raises(SpecError, match=rf"nested deeper than {MAX_NESTING} levels .* at position {4 * MAX_NESTING}$"):
        parse(prefix)
    hundred = "(" * 100 + "x >= 0" + ")" * 100
    with pytest.raises(SpecError, match=rf"nested deeper than {MAX_NESTING} levels") as caught:
        parse(hundred)
    assert "..." in str(caught.value) and len(str(caught.value)) < 400  # the formula is shortened in the message
    assert_allclose(parse("-" * 30 + "x >= 0").evaluate(columns).robustness, columns["x"])  # 30 minus signs: even


def test_arithmetic_that_leaves_the_reals_is_noted() -> None:
    columns = _ramp()
    evaluation = parse("always (x / (x - 2) <= 100)").evaluate(columns)  # x = 2 at t = 2.0 s
    assert evaluation.arithmetic_note == "division by zero at t = 2.000 s"
    overflow = parse("always (x * 1e308 >= 0)").evaluate(columns)  # the largest double is 1.797e308
    assert overflow.arithmetic_note == "overflow in '*' at t = 1.800 s"
    assert parse("always (x <= 9)").evaluate(columns).arithmetic_note is None
