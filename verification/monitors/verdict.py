"""The structured result of checking one requirement on one scenario (monitors produce it, reports format it)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Verdict:
    """Outcome of one (requirement, scenario) pair.

    ``margin`` is the signed robustness in the requirement's own ``unit``: positive = satisfied with that distance
    to violation, negative = violated by that much, None = could not be evaluated (e.g. the event it refers to
    never happened), which always counts as failed with ``reason`` saying why.
    ``t_worst_s`` is the trace time of the worst (smallest-margin) value, when it has one.
    ``unverifiable`` marks a requirement that could not be checked because the scenario's controller lacks a
    signal it needs (``reason`` names it); it counts as failed, and reports show it apart from FAIL.
    """

    requirement_id: str
    scenario_id: str
    passed: bool
    margin: float | None
    unit: str
    t_worst_s: float | None
    reason: str
    severity: str  # "must" | "should"
    unverifiable: bool = False

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form for JSON, in field order (every field is a plain value: a shallow copy is ``asdict``'s
        deep one, at a fraction of its cost for a campaign's thousands of verdicts)."""
        return dict(vars(self))
