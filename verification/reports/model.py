"""The view of a run that every report formats: requirement rows, scenario keys, cells, summary, exit code.

Cells are decided here once, so the terminal table, JUnit, HTML and JSON always agree: ``PASS``/``FAIL``
when the scenario has a verdict for the requirement, ``unverifiable`` when the scenario's controller lacks a
signal the requirement needs (it gates like ERR when the requirement is a "must" on a non-baseline scenario),
``ERR`` for every requirement of a scenario whose run errored (verdicts of a partial run are not trusted),
``n/a`` when a completed scenario has no verdict for it (the requirement does not apply by its tags).
A requirement no scenario exercises, and a scenario no requirement applies to, are listed as *not exercised*.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from slopeland.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK
from slopeland.verification.monitors.results import RunResults, ScenarioResult
from slopeland.verification.monitors.verdict import Verdict

PASS, FAIL, ERR, NA, UNVERIFIABLE = "PASS", "FAIL", "ERR", "n/a", "unverifiable"
STATUSES = (PASS, FAIL, UNVERIFIABLE, ERR, NA)
"""Every cell status, in the order reports count them."""


@dataclass(frozen=True)
class RequirementInfo:
    """What reports show of one requirement, read from any object or mapping with these names."""

    id: str
    title: str = ""
    text: str = ""
    rationale: str = ""
    severity: str = ""
    applies_to: tuple[str, ...] = ()
    unit: str = ""
    check: str = ""

    @classmethod
    def of(cls, req: Any) -> RequirementInfo:
        """Read ``id title text rationale severity applies_to unit check_summary`` of ``req``."""

        def get(name: str) -> Any:
            value = req.get(name) if isinstance(req, Mapping) else getattr(req, name, None)
            return value() if callable(value) else value

        return cls(
            id=str(get("id")),
            title=str(get("title") or ""),
            text=str(get("text") or ""),
            rationale=str(get("rationale") or ""),
            severity=str(get("severity") or ""),
            applies_to=_as_strings(get("applies_to")),
            unit=str(get("unit") or ""),
            check=str(get("check_summary") or ""),
        )


def _as_strings(value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        return (value,)
    if isinstance(value, Iterable):
        return tuple(str(v) for v in value)
    return (str(value),)


class Cell(NamedTuple):
    """One (requirement, scenario) entry: its status and the verdict behind it (None for ERR and n/a)."""

    status: str
    verdict: Verdict | None

    @property
    def text(self) -> str:
        """``"PASS +0.12"``, ``"FAIL -0.30"``, ``"FAIL"`` (margin not evaluable), ``"unverifiable"``, ``"ERR"``,
        ``"n/a"``."""
        if self.verdict is None or self.verdict.margin is None:
            return self.status
        return f"{self.status} {format_margin(self.verdict.margin)}"


def format_margin(margin: float) -> str:
    """A signed margin in at most 6 characters (``+0.12``, ``-12.30``, ``+4e-04``); JSON keeps all digits."""
    if not math.isfinite(margin):
        return f"{margin:+}"
    if margin == 0 or 0.01 <= abs(margin) < 100:
        return f"{margin:+.2f}"
    if 100 <= abs(margin) < 1e4:
        return f"{margin:+.0f}"
    return f"{margin:+.0e}"


@dataclass(frozen=True)
class ReportView:
    """Rows (requirements), columns (scenarios with short keys ``S01``...) and the cell of each pair."""

    requirements: tuple[RequirementInfo, ...]
    scenarios: tuple[ScenarioResult, ...]
    keys: Mapping[str, str]
    cells: Mapping[tuple[str, str], Cell]

    def cell(self, requirement_id: str, scenario_id: str) -> Cell:
        return self.cells[requirement_id, scenario_id]

    def failed(self) -> list[tuple[RequirementInfo, ScenarioResult, Verdict]]:
        """The verdict of every FAIL cell with its requirement and scenario, requirement-major."""
        found = []
        for r in self.requirements:
            for s in self.scenarios:
                cell = self.cell(r.id, s.scenario_id)
                if cell.status == FAIL and cell.verdict is not None:
                    found.append((r, s, cell.verdict))
        return found

    def counts(self) -> dict[str, int]:
        """Number of cells per status."""
        counts = dict.fromkeys(STATUSES, 0)
        for cell in self.cells.values():
            counts[cell.status] += 1
        return counts


def build_view(results: RunResults, requirements_meta: Sequence[Any]) -> ReportView:
    """Rows: the requirements in ``requirements_meta`` order, then any known only from verdicts."""
    reqs = [RequirementInfo.of(r) for r in requirements_meta]
    known = {r.id for r in reqs}
    for s in results.scenarios:
        for v in s.verdicts:
            if v.requirement_id not in known:
                known.add(v.requirement_id)
                reqs.append(RequirementInfo(id=v.requirement_id, severity=v.severity, unit=v.unit))
    width = len(str(len(results.scenarios)))
    keys = {s.scenario_id: f"S{i:0{max(2, width)}d}" for i, s in enumerate(results.scenarios, start=1)}
    cells: dict[tuple[str, str], Cell] = {}
    for s in results.scenarios:
        by_req = {v.requirement_id: v for v in s.verdicts}
        for r in reqs:
            v = by_req.get(r.id)
            if s.error is not None:
                cells[r.id, s.scenario_id] = Cell(ERR, None)
            elif v is None:
                cells[r.id, s.scenario_id] = Cell(NA, None)
            else:
                cells[r.id, s.scenario_id] = Cell(UNVERIFIABLE if v.unverifiable else PASS if v.passed else FAIL, v)
    return ReportView(tuple(reqs), tuple(results.scenarios), keys, cells)


def not_exercised(view: ReportView) -> dict[str, list[str]]:
    """Requirements no scenario's tags select, and scenarios no requirement applies to (errored ones excluded)."""
    completed = [s for s in view.scenarios if s.error is None]
    requirements = [r.id for r in view.requirements
                    if completed and all(view.cell(r.id, s.scenario_id).status == NA for s in completed)]  # fmt: skip
    scenarios = [s.scenario_id for s in completed if all(view.cell(r.id, s.scenario_id).status == NA
                                                           for r in view.requirements)]  # fmt: skip
    return {"requirements": requirements, "scenarios": scenarios}


def errored_gating_scenarios(results: RunResults) -> list[str]:
    """Ids of the non-baseline scenarios whose run errored: their "must" requirements could not be shown."""
    return [s.scenario_id for s in results.scenarios if s.error is not None and not s.baseline]


def exit_code(results: RunResults) -> int:
    """0 when every "must" requirement holds on every non-baseline scenario (all of which ran), else 1."""
    if results.gating_failures() or errored_gating_scenarios(results):
        return EXIT_FAILED
    return EXIT_OK


@dataclass(frozen=True)
class Summary:
    """The numbers every report leads with."""

    exit_code: int
    counts: Mapping[str, int]
    """Cells per status (PASS, FAIL, ERR, n/a)."""
    scenarios: int
    baseline_scenarios: int
    errored_scenarios: tuple[str, ...]
    gating_failures: tuple[Verdict, ...]
    errored_gating_scenarios: tuple[str, ...]


def summarize(results: RunResults, view: ReportView) -> Summary:
    """Counts of ``view``, gating failures (those of errored runs count as the error) and the exit code."""
    errored = tuple(s.scenario_id for s in results.scenarios if s.error is not None)
    return Summary(
        exit_code=exit_code(results),
        counts=view.counts(),
        scenarios=len(results.scenarios),
        baseline_scenarios=sum(s.baseline for s in results.scenarios),
        errored_scenarios=errored,
        gating_failures=tuple(v for v in results.gating_failures() if v.scenario_id not in errored),
        errored_gating_scenarios=tuple(errored_gating_scenarios(results)),
    )


def exit_meaning(code: int) -> str:
    """One phrase explaining an exit code."""
    return {
        EXIT_OK: "every must requirement holds on every non-baseline scenario",
        EXIT_FAILED: "a must requirement fails or could not be shown on a non-baseline scenario",
        EXIT_BAD_INPUT: "bad input",
    }[code]


def where_text(v: Verdict) -> str:
    """``margin -0.3 1/s at t = 4.21 s``; says "margin not evaluable" and omits the time when v lacks them."""
    text = "margin not evaluable" if v.margin is None else f"margin {v.margin:+.6g} {v.unit}".rstrip()
    return text if v.t_worst_s is None else f"{text} at t = {v.t_worst_s:.4g} s"


def mentioned_signal(text: str, names: Iterable[str]) -> str | None:
    """The name in ``names`` that ``text`` mentions first as a whole word (``phi`` is not ``phi_deg``)."""
    best: tuple[int, str] | None = None
    for name in names:
        match = re.search(rf"(?<![\w.]){re.escape(name)}(?![\w])", text)
        if match and (best is None or match.start() < best[0]):
            best = (match.start(), name)
    return None if best is None else best[1]


def safe_name(text: str) -> str:
    """``text`` reduced to ``[A-Za-z0-9._-]`` for file names and HTML anchors."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "_"
