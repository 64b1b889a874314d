"""Requirements as data: load TOML specs, validate them, and check them on a trace (one Verdict each).

A spec file holds one table per requirement, named by its stable ID::

    [LND-TD-001]
    title = "Soft touchdown: vertical speed"
    text = "The vertical speed at touchdown shall not exceed 0.5 m/s."
    rationale = "..."
    severity = "must"            # "must" gates a run, "should" is reported
    applies_to = ["all"]         # scenario tags, any of them; "all" = every scenario
    excludes = ["beyond-envelope"]  # optional: not on a scenario with any of these tags
    unit = "m/s"
    metric = "vz_touchdown"      # metric check: a scalar of trace.metrics ...
    op = "abs<="                 # ... compared with "<=", ">=" or "abs<=" ...
    threshold = 0.5              # ... this number, in ``unit``

or, for a temporal check, ``formula = "always (abs(u2) <= 0.2)"`` (STL, see :mod:`.stl`) with an optional
window ``from = "start"|"roll_engaged"|"drift_engaged"|"touchdown"`` and
``to = "roll_engaged"|"drift_engaged"|"touchdown"|"end"`` (and ``from = "abort"``, a controller's abort event);
its margin is the robustness at the window start;
or, for a duration check, ``condition = "abs(u2_demand) <= 0.21"`` with ``max_violation_s = 0.5``: the total
time in the window during which the condition does not hold may be at most that long (margin in the
condition's unit: the robustness the samples beyond the allowed ones reach, :class:`DurationCheck`).
Nothing passes vacuously: a missing event, an empty window, a metric that is None or a non-finite robustness
fails with margin None and a reason.

A requirement needs the signals its check reads: the trace's standard columns, and controller signals (those
outside :data:`~slopeland.verification.cosim.trace.STANDARD_SIGNALS`, and the 0/1 signals behind the events
``roll_engaged``/``drift_engaged`` it refers to). On a scenario whose controller lacks one, its verdict is
*unverifiable* with that reason, never n/a (which means "does not apply by its tags").

The tag :data:`BEYOND_ENVELOPE` is known in every scenario set: a scenario on terrain the vehicle is not meant
to land on (steeper than its declared envelope), where the landing requirements do not apply (they exclude it)
and the abort requirements do (requirements/envelope.toml).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from slopeland.errors import SpecError

from ..cosim.trace import STANDARD_SIGNALS, Trace
from ..validation import Fields, did_you_mean, read_toml
from .sources import (
    BUILTIN,
    RequirementSources,
    as_sources,
    default_requirements_path,
    requirement_files,
)
from .stl import Formula, parse, quoted, sample_step
from .verdict import Verdict

__all__ = [
    "BEYOND_ENVELOPE",
    "BUILTIN",
    "MARGINS_VERSION",
    "METRICS",
    "DurationCheck",
    "MetricCheck",
    "Requirement",
    "RequirementSources",
    "TemporalCheck",
    "applicable",
    "as_sources",
    "check_against",
    "default_requirements_path",
    "evaluate",
    "evaluate_all",
    "load_requirements",
    "requirement_files",
]


class MetricSource(NamedTuple):
    """What a runner metric depends on: the events it needs, and the event whose time it is taken at."""

    needs: tuple[str, ...]
    at: str | None


_TD = MetricSource(("touchdown",), "touchdown")
_ROLL = MetricSource(("roll_engaged",), "roll_engaged")
#: The numeric metrics of ``trace.metrics`` a metric check may name (the runner's contract).
METRICS: dict[str, MetricSource] = {
    "t_touchdown": _TD,
    "vz_touchdown": _TD,
    "vy_touchdown": _TD,
    "v_normal_touchdown": _TD,
    "v_tangential_touchdown": _TD,
    "phi_touchdown_deg": _TD,
    "roll_error_touchdown_deg": _TD,
    "other_foot_gap_m": _TD,
    "y_drift": _TD,
    "rmse_div": MetricSource(("touchdown",), None),
    "rmse_y2": MetricSource(("roll_engaged", "touchdown"), None),
    "rmse_div_descent": MetricSource(("descent_end",), None),
    "h_descent_end_m": MetricSource(("descent_end",), "descent_end"),
    "t_roll_engaged": _ROLL,
    "h_roll_engaged_m": _ROLL,
    "alpha_deg": MetricSource((), None),
    "max_abs_phi_deg": MetricSource((), None),
    "max_u1_N": MetricSource((), None),
    "min_u1_N": MetricSource((), None),
    "max_abs_u2_Nm": MetricSource((), None),
    "t_drift_engaged": MetricSource(("drift_engaged",), "drift_engaged"),
    "steps": MetricSource((), None),
    "wall_s": MetricSource((), None),
}

_MARGINS = {
    "<=": lambda value, limit: limit - value,
    ">=": lambda value, limit: value - limit,
    "abs<=": lambda value, limit: limit - abs(value),
}
WINDOW_STARTS = ("start", "roll_engaged", "drift_engaged", "descent_end", "touchdown", "abort")
WINDOW_ENDS = ("roll_engaged", "drift_engaged", "descent_end", "touchdown", "end")
_TRACE_ENDS = ("start", "end")
SEVERITIES = ("must", "should")
ALL_TAGS = "all"
MARGINS_VERSION = 2
"""What the verdicts' margins mean: 2 since duration checks grade theirs in the condition's unit (1: the time
budget left [s]). Campaign and falsification stores record it; a resume across a change is refused."""
BEYOND_ENVELOPE = "beyond-envelope"
"""The tag of a scenario beyond the vehicle's landing envelope (module docstring): known in every set."""

_ID = re.compile(r"[A-Z][A-Z0-9]*(-[A-Z0-9]+)+")
_COMMON = ("title", "text", "rationale", "severity", "applies_to", "unit")
_OPTIONAL = ("scale", "excludes")
_TEMPORAL = ("formula", "from", "to")
_DURATION = ("condition", "max_violation_s", "from", "to")
_METRIC = ("metric", "op", "threshold")
_CHECK_KEYS = ("formula", "condition", "metric")
#: Events a controller provides through a 0/1 signal of the same name (the first sample where it is 1).
EVENT_SIGNALS = {"roll_engaged": "roll_engaged", "drift_engaged": "drift_engaged", "abort": "abort"}


class Assessment(NamedTuple):
    """The outcome of one check: margin (None = not evaluable), time of the worst value, one-line reason."""

    margin: float | None
    t_worst_s: float | None
    reason: str


def _fmt(value: float) -> str:
    return f"{value:.4g}"


@dataclass(frozen=True)
class MetricCheck:
    """``metric`` (a scalar of ``trace.metrics``) compared with ``threshold`` by ``op``."""

    metric: str
    op: str  # "<=" | ">=" | "abs<="
    threshold: float

    def summary(self) -> str:
        """One line, e.g. ``|vz_touchdown| <= 0.5``."""
        shown = f"|{self.metric}|" if self.op == "abs<=" else self.metric
        return f"{shown} {self.op.removeprefix('abs')} {_fmt(self.threshold)}"

    def signals(self) -> set[str]:
        return _event_signals(*METRICS[self.metric].needs)

    def assess(self, trace: Trace, unit: str) -> Assessment:
        source = METRICS[self.metric]
        value = trace.metrics.get(self.metric)
        if value is None:
            missing = [event for event in source.needs if trace.events.get(event) is None]
            why = f"no {missing[0]}: event never happened" if missing else "not computed by the runner"
            return Assessment(None, None, f"{self.metric} undefined, {why}")
        value = float(value)
        if not math.isfinite(value):
            return Assessment(None, None, f"{self.metric} = {value} is not finite")
        margin = _MARGINS[self.op](value, self.threshold)
        limit = f"{self.summary()} {unit}"
        at = trace.events.get(source.at) if source.at else None
        return Assessment(margin, at, f"{self.metric} = {_fmt(value)} {unit}, limit {limit}")


@dataclass(frozen=True)
class TemporalCheck:
    """An STL ``formula`` evaluated on the trace window between two events, taken at the window start."""

    formula: Formula
    start: str = "start"
    end: str = "end"

    def summary(self) -> str:
        """One line: the formula and its window, e.g. ``always (abs(u2) <= 0.2) on [start, end]``."""
        return f"{self.formula.text} on [{self.start}, {self.end}]"

    def signals(self) -> set[str]:
        return set(self.formula.signals) | _event_signals(self.start, self.end)

    def assess(self, trace: Trace, unit: str) -> Assessment:
        window = _window(trace, self.formula, self.start, self.end)
        if isinstance(window, Assessment):
            return window
        window, span = window
        evaluation = self.formula.evaluate(window.columns, sample_step(trace.t))
        robustness = float(evaluation.robustness[0])
        if not math.isfinite(robustness):
            why = "no sample inside the formula's time bounds" if math.isinf(robustness) else "undefined"
            return Assessment(
                None, None, f"robustness {robustness} ({evaluation.arithmetic_note or why}) in window {span}"
            )
        t_worst = evaluation.worst_time(0)
        reason = f"robustness {robustness:+.4g} {unit} over {span}, worst at t = {t_worst:.3f} s"
        return Assessment(robustness, t_worst, reason)


@dataclass(frozen=True)
class DurationCheck:
    """A pointwise ``condition`` may fail for at most ``max_violation_s`` in total over the window.

    Each sample whose condition robustness is negative counts one sample step, so the check holds exactly when
    at most m = floor(max_violation_s / dt) samples have a negative robustness, that is when the (m+1)-th
    smallest robustness is >= 0. That order statistic is the margin, in the condition's unit (N for a thrust
    range): how far the condition is from failing for more than the allowance, graded where it never fails (the
    closest approach of the samples beyond the m worst) and where it fails too long (how much the (m+1)-th
    worst sample misses by). The worst time is that sample's. A window whose samples count no more than
    ``max_violation_s`` (a run shorter than the allowance) is not evaluable: the check could not fail there.
    """

    condition: Formula
    max_violation_s: float
    start: str = "start"
    end: str = "end"

    def summary(self) -> str:
        """One line, e.g. ``time where not (abs(u2_demand) <= 0.21) <= 0.5 s on [start, end]``."""
        return f"time where not ({self.condition.text}) <= {_fmt(self.max_violation_s)} s on [{self.start}, {self.end}]"

    @property
    def formula(self) -> Formula:
        """The formula of the check (its condition), as a temporal check's."""
        return self.condition

    def signals(self) -> set[str]:
        return set(self.formula.signals) | _event_signals(self.start, self.end)

    def assess(self, trace: Trace, unit: str) -> Assessment:
        window = _window(trace, self.condition, self.start, self.end)
        if isinstance(window, Assessment):
            return window
        window, span = window
        dt = sample_step(trace.t) or 0.0
        allowed = allowed_samples(self.max_violation_s, dt) if dt > 0.0 else len(window)
        if len(window) * dt <= self.max_violation_s or allowed >= len(window):
            return Assessment(None, None, f"window {span} counts {len(window) * dt:.4g} s, not more than the "
                              f"{_fmt(self.max_violation_s)} s allowed: the check cannot fail there")  # fmt: skip
        evaluation = self.condition.evaluate(window.columns, dt)
        robustness = evaluation.robustness
        if not np.isfinite(robustness).all():
            return Assessment(None, None, f"condition robustness not finite in window {span}")
        violated_s = float(np.count_nonzero(robustness < 0.0)) * dt
        k_decides = int(np.argpartition(robustness, allowed)[allowed])
        margin = float(robustness[k_decides])
        t_decides = float(window.t[k_decides])
        reason = (f"condition false for {violated_s:.4g} s in total over {span} (at most "
                  f"{_fmt(self.max_violation_s)} s); beyond its {allowed} worst samples the condition's robustness "
                  f"is at least {margin:+.4g} {unit} (at t = {t_decides:.3f} s)")  # fmt: skip
        return Assessment(margin, t_decides, reason)


def allowed_samples(max_violation_s: float, dt_s: float) -> int:
    """How many samples of step ``dt_s`` may fail within ``max_violation_s``: floor(D / dt), robust to the
    rounding of D / dt (0.5 s at 0.01 s is 50 samples, not 49)."""
    return math.floor(max_violation_s / dt_s * (1.0 + 1e-12))


def _event_signals(*events: str) -> set[str]:
    return {EVENT_SIGNALS[e] for e in events if e in EVENT_SIGNALS}


def _window(trace: Trace, formula: Formula, start: str, end: str) -> tuple[Trace, str] | Assessment:
    """The trace between two events and its span text, or the Assessment saying why there is none."""
    times = [None if event in _TRACE_ENDS else trace.events.get(event) for event in (start, end)]
    for event, t_event in zip((start, end), times, strict=True):
        if event not in _TRACE_ENDS and t_event is None:
            return Assessment(None, None, f"no {event}: event never happened")
    window = trace.window(*times)
    if len(window) == 0:
        return Assessment(None, None, f"empty window from {start} to {end}")
    t = window.t
    span = f"[{t[0]:.3f}, {t[-1]:.3f}] s"
    for name in formula.signals:
        column = window.columns.get(name)
        if column is not None and not np.isfinite(column).all():
            t_bad = float(t[np.argmin(np.isfinite(column))])
            return Assessment(None, t_bad, f"non-finite {name} at t = {t_bad:.3f} s in window {span}")
    return window, span


@dataclass(frozen=True)
class Requirement:
    """One requirement: identity and plain-language text, where it applies, and its formal check."""

    id: str
    title: str
    text: str
    rationale: str
    severity: str  # "must" | "should"
    applies_to: tuple[str, ...]
    unit: str
    check: MetricCheck | TemporalCheck | DurationCheck
    source: str  # the file it was loaded from
    scale: float | None = None
    """Optional typical size of the margin, in ``unit`` (``slopeland falsify --combined`` divides margins by it)."""
    excludes: tuple[str, ...] = ()
    """Scenario tags it does not apply to, whatever ``applies_to`` says."""

    @property
    def check_summary(self) -> str:
        """The formal check in one line (reports show it beside the requirement text)."""
        return self.check.summary()

    @property
    def controller_signals(self) -> frozenset[str]:
        """The signals its check needs that only a controller can provide (not standard trace columns)."""
        return frozenset(self.check.signals() - STANDARD_SIGNALS)


def load_requirements(sources: str | Path | Sequence[str | Path]) -> list[Requirement]:
    """All requirements of the sources (a TOML file, a folder of them, ``builtin``, or a sequence of these).

    IDs must be unique across all of them.
    """
    requirements: list[Requirement] = []
    seen: dict[str, str] = {}
    for file in requirement_files(sources):
        for requirement in _load_file(file):
            if requirement.id in seen:
                raise SpecError(f"{file} [{requirement.id}]: duplicate ID (first defined in {seen[requirement.id]})")
            seen[requirement.id] = str(file)
            requirements.append(requirement)
    return requirements


def check_against(requirements: Iterable[Requirement], known_signals: set[str] | None, known_tags: set[str]) -> None:
    """Raise :class:`SpecError` for a signal not in ``known_signals`` (None: signals are not checked) or a tag not
    in ``known_tags``.

    The runner calls this before running, with the trace's column names and the scenario set's tags.
    """
    for requirement in requirements:
        where = f"{requirement.source} [{requirement.id}]"
        for key, tags in (("applies_to", requirement.applies_to), ("excludes", requirement.excludes)):
            for tag in tags:
                if tag != ALL_TAGS and tag not in known_tags:
                    raise SpecError(f"{where}: unknown tag '{tag}' in {key}{did_you_mean(tag, known_tags)}")
        formula = getattr(requirement.check, "formula", None)  # a metric check has none
        if formula is not None and known_signals is not None:
            for name, pos in formula.signals.items():
                if name not in known_signals:
                    raise SpecError(
                        f"{where}: unknown signal '{name}' in formula {quoted(formula.text)} at position {pos}"
                        f"{did_you_mean(name, known_signals)}"
                    )


def applicable(requirement: Requirement, tags: Iterable[str]) -> bool:
    """True when the requirement applies to a scenario with these tags ("all", or any tag in common) and it
    excludes none of them."""
    tags = set(tags)
    return (ALL_TAGS in requirement.applies_to or not tags.isdisjoint(requirement.applies_to)) and tags.isdisjoint(
        requirement.excludes
    )


def evaluate(requirement: Requirement, trace: Trace, scenario_id: str) -> Verdict:
    """Check one requirement on one trace: unverifiable when the trace lacks a controller signal it needs."""
    missing = sorted(requirement.controller_signals - set(trace.columns))
    if missing:
        reason = f"controller {trace.info.controller_name or '?'} has no signal {', '.join(missing)}"
        return Verdict(requirement.id, scenario_id, False, None, requirement.unit, None, reason,
                       requirement.severity, unverifiable=True)  # fmt: skip
    try:
        margin, t_worst_s, reason = requirement.check.assess(trace, requirement.unit)
    except SpecError as error:
        raise SpecError(f"{requirement.source} [{requirement.id}]: {error}") from None
    return Verdict(
        requirement_id=requirement.id,
        scenario_id=scenario_id,
        passed=margin is not None and margin >= 0.0,
        margin=margin,
        unit=requirement.unit,
        t_worst_s=t_worst_s,
        reason=reason,
        severity=requirement.severity,
    )


def evaluate_all(
    requirements: Iterable[Requirement], trace: Trace, scenario_id: str, tags: Iterable[str]
) -> list[Verdict]:
    """Verdicts of the requirements that apply to a scenario with ``tags``, in spec order."""
    tags = tuple(tags)
    return [evaluate(r, trace, scenario_id) for r in requirements if applicable(r, tags)]


def _load_file(file: Path) -> list[Requirement]:
    tables = read_toml(file, SpecError)
    return [_requirement(file, key, table) for key, table in tables.items()]


def _requirement(file: Path, req_id: str, table: Any) -> Requirement:
    where = f"{file} [{req_id}]"
    if not isinstance(table, dict):
        raise SpecError(f"{where}: expected a requirement table, got a {type(table).__name__}")
    if not _ID.fullmatch(req_id):
        raise SpecError(f"{where}: ID must be upper-case words joined by '-', e.g. 'LND-TD-001'")
    allowed = dict.fromkeys((*_COMMON, *_OPTIONAL, *_TEMPORAL, *_DURATION, *_METRIC))
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise SpecError(f"{where}: unknown field '{unknown[0]}' (allowed: {', '.join(allowed)})")
    missing = [key for key in _COMMON if key not in table]
    if missing:
        raise SpecError(f"{where}: missing field '{missing[0]}'")
    if sum(key in table for key in _CHECK_KEYS) != 1:
        raise SpecError(f"{where}: needs exactly one of 'formula' (temporal check), 'condition' (duration check) "
                        "or 'metric' (metric check)")  # fmt: skip
    fields = Fields(where, error=SpecError)
    tags = table["applies_to"]
    if not isinstance(tags, list) or not tags or not all(isinstance(tag, str) and tag for tag in tags):
        raise fields.fail("applies_to", f"must be a non-empty list of tags (got {tags!r})")
    excludes = table.get("excludes", [])
    if not isinstance(excludes, list) or not all(isinstance(tag, str) and tag and tag != ALL_TAGS for tag in excludes):
        raise fields.fail("excludes", f"must be a list of scenario tags (got {excludes!r})")
    return Requirement(
        id=req_id,
        title=fields.string("title", table["title"]).strip(),
        text=fields.string("text", table["text"]).strip(),
        rationale=fields.string("rationale", table["rationale"]).strip(),
        severity=fields.choice("severity", table["severity"], SEVERITIES),
        applies_to=tuple(tags),
        unit=fields.string("unit", table["unit"]).strip(),
        check=_CHECK_PARSERS[next(key for key in _CHECK_KEYS if key in table)](table, fields),
        source=str(file),
        scale=fields.number("scale", table["scale"], gt=0.0) if "scale" in table else None,
        excludes=tuple(excludes),
    )


def _formula(table: Mapping[str, Any], key: str, fields: Fields) -> Formula:
    text = fields.string(key, table[key]).strip()  # its own error names the field once
    try:
        return parse(text)
    except SpecError as error:
        raise SpecError(f"{fields.where}: {error}") from None


def _window_events(table: Mapping[str, Any], fields: Fields) -> tuple[str, str]:
    return (fields.choice("from", table.get("from", "start"), WINDOW_STARTS),
            fields.choice("to", table.get("to", "end"), WINDOW_ENDS))  # fmt: skip


def _temporal(table: Mapping[str, Any], fields: Fields) -> TemporalCheck:
    _forbid(table, _METRIC, "metric", fields.where)
    _forbid(table, ("max_violation_s",), "duration", fields.where)
    return TemporalCheck(_formula(table, "formula", fields), *_window_events(table, fields))


def _duration(table: Mapping[str, Any], fields: Fields) -> DurationCheck:
    _forbid(table, _METRIC, "metric", fields.where)
    if "max_violation_s" not in table:
        raise SpecError(f"{fields.where}: a duration check needs 'max_violation_s'")
    limit = fields.number("max_violation_s", table["max_violation_s"], ge=0.0)
    return DurationCheck(_formula(table, "condition", fields), limit, *_window_events(table, fields))


def _metric(table: Mapping[str, Any], fields: Fields) -> MetricCheck:
    _forbid(table, _TEMPORAL, "temporal", fields.where)
    _forbid(table, _DURATION, "duration", fields.where)
    metric = fields.string("metric", table["metric"]).strip()
    if metric not in METRICS:
        raise fields.fail("metric", f"unknown metric '{metric}'{did_you_mean(metric, METRICS)}")
    op = fields.choice("op", table.get("op"), tuple(_MARGINS))
    return MetricCheck(metric, op, fields.number("threshold", table.get("threshold")))


_CHECK_PARSERS = {"formula": _temporal, "condition": _duration, "metric": _metric}


def _forbid(table: Mapping[str, Any], keys: tuple[str, ...], kind: str, where: str) -> None:
    for key in keys:
        if key in table:
            raise SpecError(f"{where}: field '{key}' belongs to {kind} checks")
