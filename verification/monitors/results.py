"""Results of a verification run: one :class:`ScenarioResult` per scenario, gathered in a :class:`RunResults`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..cosim.trace import Trace
from .verdict import Verdict


@dataclass
class ScenarioResult:
    """One scenario's outcome: its trace (None if the run errored), verdicts, and error reason if any.

    ``scenario`` is the validated scenario as plain data (``id``, ``tags``, ``controller`` table, ...);
    ``baseline`` is True when the scenario is tagged ``baseline`` (reported, but not setting the exit code).
    """

    scenario_id: str
    scenario: Mapping[str, Any]
    trace: Trace | None
    verdicts: list[Verdict] = field(default_factory=list)
    error: str | None = None

    @property
    def tags(self) -> tuple[str, ...]:
        return tuple(self.scenario.get("tags", ()))

    @property
    def baseline(self) -> bool:
        return "baseline" in self.tags


@dataclass
class RunResults:
    """All scenario results of one ``slopeland verify`` (or campaign) run, plus provenance for results.json."""

    scenarios: list[ScenarioResult]
    provenance: dict[str, Any] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)
    partial: str | None = None
    """Why the run covers only some scenarios (an interrupt), or None when it is complete."""
    replay: dict[str, str] = field(default_factory=dict)
    """Scenario id -> the shell command that flies that scenario again, alone (reports show it)."""
    kind: str = "verify"
    """What produced the results: "verify" or "campaign" (results.json says so; compare reads it)."""
    plant_warnings: list[str] = field(default_factory=list)
    """What the preflight found about the plant that every report carries (units, conformance, skips)."""
    conformance: dict[str, Any] = field(default_factory=dict)
    """The plant's conformance: ``skipped`` rows (row -> why), ``contact_case``, ``start`` of the manoeuvres."""

    def gating_failures(self) -> list[Verdict]:
        """Failed "must" verdicts on non-baseline scenarios: these set exit code 1."""
        return [
            v for s in self.scenarios if not s.baseline for v in s.verdicts if v.severity == "must" and not v.passed
        ]
