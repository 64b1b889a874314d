"""What a requirement looks at: the signals its check compares, with their limits, window and instant.

Plots (one per failed requirement, markers on the per-scenario panels), recordings (threshold lines) and
``slopeland compare`` (the default tolerance: a fraction of the threshold) read this one description:

- a temporal check ``formula`` gives one :class:`CheckedSignal` per compared expression: ``abs(e) <= c`` plots
  ``e`` between -c and c, ``e <= c`` / ``e >= c`` one limit, ``e <= f`` (both sides signals) plots ``e`` against
  the curve ``f``; the window is the check's ``from``/``to``;
- a metric check gives the trace signal the metric is taken from (``vz_touchdown`` -> ``vZ`` at touchdown,
  ``y_drift`` -> ``Y - Y(0)`` at touchdown, ``rmse_div`` -> ``track_error`` over [start, touchdown], time metrics
  such as ``t_touchdown`` -> ``h`` with a limit on the time axis); metrics without a signal (``steps``) give none.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..cosim.trace import Trace, signal_columns
from .requirements import (
    METRICS,
    DurationCheck,
    MetricCheck,
    Requirement,
    TemporalCheck,
)
from .stl import (
    Arith,
    Compare,
    Const,
    Evaluation,
    Formula,
    Node,
    Signal,
    Term,
    Unary,
    nodes,
)

__all__ = ["CheckedSignal", "checked_signals", "term_text", "threshold_scale"]

Values = Callable[[Trace], np.ndarray]


@dataclass(frozen=True)
class CheckedSignal:
    """One compared signal: how to compute it from a trace, its limits, window and evaluation instant.

    ``lower``/``upper`` are numbers (horizontal lines); ``limit`` a curve (``e <= f``) when the other side is a
    signal too. ``at`` is the event a metric is taken at (None: a temporal check, or a statistic over the
    window); ``time_limit_s`` a limit on the time axis (time metrics). ``signals`` are the trace columns read.
    """

    label: str
    unit: str
    values: Values
    signals: tuple[str, ...]
    lower: float | None = None
    upper: float | None = None
    limit: Values | None = None
    window: tuple[str, str] = ("start", "end")
    at: str | None = None
    time_limit_s: float | None = None


def _column(name: str) -> Values:
    return lambda trace: _columns(trace)[name]


def _columns(trace: Trace) -> dict[str, np.ndarray]:
    return signal_columns(trace.columns)


def _drift(trace: Trace) -> np.ndarray:
    Y = trace.columns["Y"]
    return Y - Y[0]


def _other_foot_gap(trace: Trace) -> np.ndarray:
    c = trace.columns
    return np.maximum(c["h_L"], c["h_R"]) - trace.info.h_contact_m


def _v_normal(trace: Trace) -> np.ndarray:
    c = trace.columns
    return c["vZ"] * np.cos(c["alpha"]) - c["vY"] * np.sin(c["alpha"])


def _v_tangential(trace: Trace) -> np.ndarray:
    c = trace.columns
    return c["vY"] * np.cos(c["alpha"]) + c["vZ"] * np.sin(c["alpha"])


_METRIC_SIGNALS: dict[str, tuple[str, Values, tuple[str, ...]]] = {
    "vz_touchdown": ("vZ", _column("vZ"), ("vZ",)),
    "vy_touchdown": ("vY", _column("vY"), ("vY",)),
    "v_normal_touchdown": ("v normal to terrain", _v_normal, ("vZ", "vY")),
    "v_tangential_touchdown": ("v along terrain", _v_tangential, ("vY", "vZ")),
    "phi_touchdown_deg": ("phi_deg", _column("phi_deg"), ("phi_deg",)),
    "roll_error_touchdown_deg": ("roll_error_deg", _column("roll_error_deg"), ("roll_error_deg",)),
    "other_foot_gap_m": ("max(h_L, h_R) - h_contact", _other_foot_gap, ("h_L", "h_R")),
    "y_drift": ("Y - Y(0)", _drift, ("Y",)),
    "rmse_div": ("track_error", _column("track_error"), ("track_error",)),
    "rmse_div_descent": ("track_error", _column("track_error"), ("track_error",)),
    "h_descent_end_m": ("h", _column("h"), ("h",)),
    "rmse_y2": ("y2", _column("y2"), ("y2",)),
    "h_roll_engaged_m": ("h", _column("h"), ("h",)),
    "alpha_deg": ("alpha_deg", _column("alpha_deg"), ("alpha_deg",)),
    "max_abs_phi_deg": ("phi_deg", _column("phi_deg"), ("phi_deg",)),
    "max_u1_N": ("u1", _column("u1"), ("u1",)),
    "min_u1_N": ("u1", _column("u1"), ("u1",)),
    "max_abs_u2_Nm": ("u2", _column("u2"), ("u2",)),
}
"""Metric -> (label, signal it is taken from, columns read); time metrics (``t_*``) plot the height."""
_WINDOWS = {"rmse_div": ("start", "touchdown"), "rmse_div_descent": ("start", "descent_end"),
            "rmse_y2": ("roll_engaged", "touchdown")}  # fmt: skip


def metric_columns(metric: str) -> tuple[str, ...]:
    """The trace columns a metric is taken from (``vz_touchdown``: vZ); empty for a name that is no such metric."""
    return _METRIC_SIGNALS[metric][2] if metric in _METRIC_SIGNALS else ()


def checked_signals(requirement: Requirement) -> list[CheckedSignal]:
    """The signals ``requirement`` compares (empty for a metric that no trace signal shows)."""
    check = requirement.check
    if isinstance(check, TemporalCheck | DurationCheck):  # (a duration margin is in its condition's unit too)
        return _formula_signals(check, requirement.unit)
    return _metric_signals(check, requirement.unit)


def _metric_signals(check: MetricCheck, unit: str) -> list[CheckedSignal]:
    at = METRICS[check.metric].at
    if check.metric.startswith("t_"):
        event = check.metric.removeprefix("t_")
        return [CheckedSignal("h", "m", _column("h"), ("h",), window=("start", event), time_limit_s=check.threshold)]
    if check.metric not in _METRIC_SIGNALS:
        return []
    label, values, signals = _METRIC_SIGNALS[check.metric]
    lower, upper = _limits("abs<=" if check.metric.startswith("rmse_") else check.op, check.threshold)
    window = _WINDOWS.get(check.metric, ("start", at or "end"))
    return [CheckedSignal(label, unit, values, signals, lower, upper, window=window, at=at)]


def _limits(op: str, threshold: float) -> tuple[float | None, float | None]:
    if op == "abs<=":
        return -abs(threshold), abs(threshold)
    return (None, threshold) if op in ("<=", "<") else (threshold, None)


def _formula_signals(check: TemporalCheck | DurationCheck, unit: str) -> list[CheckedSignal]:
    """The compared signals, in the requirement's ``unit``."""
    merged: dict[str, CheckedSignal] = {}
    for compare in comparisons(check.formula.root):
        found = _compared(compare, check, unit)
        if found is None:
            continue
        old = merged.get(found.label)
        if old is not None:  # e.g. (u1 >= 0) and (u1 <= 8): one signal, both limits
            found = replace(found, lower=_pick(old.lower, found.lower), upper=_pick(old.upper, found.upper),
                            limit=old.limit or found.limit)  # fmt: skip
        merged[found.label] = found
    return list(merged.values())


def _pick(a: float | None, b: float | None) -> float | None:
    return a if b is None else b


def _compared(compare: Compare, check: TemporalCheck | DurationCheck, unit: str) -> CheckedSignal | None:
    """The signal side of one comparison with its limit(s)."""
    left, right, op = compare.left, compare.right, compare.op
    if isinstance(left, Const) and not isinstance(right, Const):
        left, right, op = right, left, {"<": ">", "<=": ">=", ">": "<", ">=": "<="}.get(op, op)
    if isinstance(left, Const) or op in ("==", "!=="):
        return None
    window = (check.start, check.end)
    if isinstance(right, Const):
        c = right.value
        if isinstance(left, Unary) and left.op == "abs" and op in ("<", "<="):
            term = left.operand
            return CheckedSignal(term_text(term), unit, _term_values(check, term), _names(term), -c, c, window=window)
        lower, upper = _limits(op, c)
        return CheckedSignal(term_text(left), unit, _term_values(check, left), _names(left), lower, upper,
                             window=window)  # fmt: skip
    names = tuple(dict.fromkeys(_names(left) + _names(right)))
    return CheckedSignal(term_text(left), unit, _term_values(check, left), names, limit=_term_values(check, right),
                         window=window)  # fmt: skip


def _term_values(check: TemporalCheck | DurationCheck, term: Term) -> Values:
    """The term's value at every sample (an arithmetic term has no time bounds: no step needed)."""
    only_term = Formula(term_text(term), term, {})  # type: ignore[arg-type]

    def values(trace: Trace) -> np.ndarray:
        return Evaluation(only_term, _columns(trace), trace.t, None).robustness

    return values


def comparisons(node: Node | Term) -> list[Compare]:
    """Every comparison in a formula, left to right."""
    return [n for n in nodes(node) if isinstance(n, Compare)]


def _names(term: Term) -> tuple[str, ...]:
    """The signals a term reads, left to right, each once."""
    return tuple(dict.fromkeys(n.name for n in nodes(term) if isinstance(n, Signal)))


_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2}


def term_text(term: Term, parent: int = 0) -> str:
    """An arithmetic term as formula text: ``(div_L + div_R) / 2 - setpoint``, ``abs(u2)``."""
    if isinstance(term, Const):
        return f"{term.value:g}"
    if isinstance(term, Signal):
        return term.name
    if isinstance(term, Unary):
        inner = term_text(term.operand)
        return f"abs({inner})" if term.op == "abs" else f"-{term_text(term.operand, 3)}"
    level = _PRECEDENCE[term.op]
    text = f"{term_text(term.left, level)} {term.op} {term_text(term.right, level + 1)}"
    return f"({text})" if level < parent else text


def threshold_scale(requirement: Requirement) -> float | None:
    """The size of the requirement's threshold: |threshold| of a metric check, the largest constant a formula or
    a duration check's condition compares with (time bounds excluded: a duration margin is in the condition's
    unit); None when there is none or it is 0."""
    check = requirement.check
    if isinstance(check, MetricCheck):
        values = [abs(check.threshold)]
    else:
        values = [abs(c) for compare in comparisons(check.formula.root) for c in _offsets(compare)]
    scale = max(values, default=0.0)
    return scale if scale > 0 and math.isfinite(scale) else None


def _offsets(compare: Compare) -> list[float]:
    """The constants a comparison compares with: a constant side, or constants added to a signal side (an
    explicit stack, left to right: no recursion limit)."""
    found: list[float] = []
    stack: list[Compare | Term] = [compare]
    while stack:
        node = stack.pop()
        if isinstance(node, Const):
            found.append(node.value)
        elif isinstance(node, Compare) or (isinstance(node, Arith) and node.op in "+-"):
            stack += (node.right, node.left)
    return found
