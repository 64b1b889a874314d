"""The view of a run that every report formats: requirement rows, scenario keys, cells, summary, exit code.

Cells are decided here once, so the terminal table, JUnit, HTML and JSON always agree: ``PASS``/``FAIL``
when the scenario has a verdict for the requirement, ``unverifiable`` when the scenario's controller lacks a
signal the requirement needs (it gates like ERR when the requirement is a "must" on a non-baseline scenario),
``ERR`` for every requirement of a scenario whose run errored (verdicts of a partial run are not trusted),
``n/a`` when a completed scenario has no verdict for it (the requirement does not apply by its tags).
A requirement no scenario exercises, and a scenario no requirement applies to, are listed as *not exercised*.
"""

from __future__ import annotations

import functools
import hashlib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from slopeland.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK

from ..monitors.results import RunResults, ScenarioResult
from ..monitors.verdict import Verdict

PASS, FAIL, ERR, NA, UNVERIFIABLE = "PASS", "FAIL", "ERR", "n/a", "unverifiable"


@dataclass(frozen=True)
class Status:
    """How every report shows one cell status; :data:`STATUSES` holds one entry per status (add one there).

    ``failing``: the cell counts as a failure (a gating one on a "must" row of a non-baseline scenario);
    ``junit``: the child element of its JUnit test case when it gates (None: a passing test case);
    ``short``: the compact matrix text (the margin follows it); ``ansi``: terminal colour; ``css``: HTML class
    with background ``bg`` and text colour ``fg``.
    """

    name: str
    failing: bool
    junit: str | None
    short: str
    ansi: str
    css: str
    bg: str
    fg: str
    meaning: str


STATUSES: dict[str, Status] = {
    s.name: s
    for s in (
        Status(PASS, False, None, "\u2713", "\033[32m", "pass", "#e3f4e3", "#1d5e20", "holds (margin >= 0)"),
        Status(FAIL, True, "failure", "\u2717", "\033[31m", "fail", "#f5c2c2", "#7a0000", "violated or not evaluable"),
        Status(UNVERIFIABLE, True, "error", "UNV", "\033[35m", "unv", "#ead6f5", "#4b1d66", "lacks a signal"),
        Status(ERR, True, "error", "ERR", "\033[33m", "err", "#ffe08a", "#5c4300", "the run errored: not shown"),
        Status(NA, False, "skipped", "n/a", "\033[2m", "na", "#f2f2f2", "#8a8a8a", "does not apply to the scenario"),
    )
}
"""Every cell status in display order (terminal colours, HTML classes and filters, JUnit elements read it)."""


@dataclass(frozen=True)
class RequirementInfo:
    """What reports show of one requirement, read from any object or mapping with these names."""

    id: str
    title: str = ""
    text: str = ""
    rationale: str = ""
    severity: str = ""
    applies_to: tuple[str, ...] = ()
    excludes: tuple[str, ...] = ()
    unit: str = ""
    check: str = ""
    threshold: float | None = None
    """The size of the check's threshold (:func:`~slopeland.verification.monitors.checked.threshold_scale`)."""

    @property
    def scope(self) -> str:
        """Where it applies, in words: ``"all"``, ``"indi-flow"``, ``"all except beyond-envelope"``."""
        scope = ", ".join(self.applies_to) or "?"
        return f"{scope} except {', '.join(self.excludes)}" if self.excludes else scope

    @classmethod
    def of(cls, req: Any) -> RequirementInfo:
        """Read ``id title text rationale severity applies_to excludes unit check_summary`` of ``req``."""
        from ..monitors.checked import threshold_scale  # (the monitors: only when needed)
        from ..monitors.requirements import Requirement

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
            excludes=_as_strings(get("excludes")),
            unit=str(get("unit") or ""),
            check=str(get("check_summary") or ""),
            threshold=threshold_scale(req) if isinstance(req, Requirement) else _number(get("threshold")),
        )


def _number(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _as_strings(value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        return (value,)
    if isinstance(value, Iterable):
        return tuple(str(v) for v in value)
    return (str(value),)


class Cell(NamedTuple):
    """One (requirement, scenario) entry: its status, the verdict behind it (None for ERR and n/a), why."""

    status: str
    verdict: Verdict | None
    note: str = ""
    """Why a cell without a verdict has its status (the run's error, the tags it does not apply to)."""

    @property
    def reason(self) -> str:
        """One line: the verdict's reason with margin and time, or the note."""
        if self.verdict is None or self.status == UNVERIFIABLE:
            return self.note
        v = self.verdict
        return v.reason if v.passed else f"{where_text(v)}: {v.reason}"

    @property
    def failing(self) -> bool:
        return STATUSES[self.status].failing

    @property
    def text(self) -> str:
        """``"PASS +0.12"``, ``"FAIL -0.30"``, ``"FAIL n/e"`` (margin not evaluable), ``"ERR"`` or ``"n/a"``."""
        if self.verdict is None or self.status == UNVERIFIABLE:
            return self.status
        if self.verdict.margin is None:
            return f"{self.status} n/e"
        return f"{self.status} {format_margin(self.verdict.margin)}"


def format_margin(margin: float) -> str:
    """A signed margin in at most 7 characters, in fixed point from 1e-4 up (``+0.12``, ``-12.30``, ``+0.002``,
    ``-0.0005``; ``+4e-05`` below, ``+2e+04`` from 1e4 up); JSON keeps all digits."""
    if not math.isfinite(margin):
        return f"{margin:+}"
    size = abs(margin)
    if margin == 0 or 0.01 <= size < 100:
        return f"{margin:+.2f}"
    if 100 <= size < 1e4:
        return f"{margin:+.0f}"
    if 1e-4 <= size < 0.01:
        return f"{margin:+.1g}" if f"{size:.1g}" != "0.01" else f"{margin:+.2f}"  # (0.0099 rounds to 0.01)
    return f"{margin:+.0e}"


def compact_margin(margin: float) -> str:
    """A signed margin in at most 4 characters for the matrix (``+.49``, ``-1.7``, ``+12``, ``-2e3``), 5 below
    0.005 (``-2e-3``: a failing margin never reads ``-.00``)."""
    if not math.isfinite(margin):
        return f"{margin:+}"
    sign, size = ("-" if margin < 0 else "+"), abs(margin)
    if 0 < size < 0.005:
        return f"{sign}{size:.0e}".replace("e-0", "e-")
    if size < 0.995:
        return f"{sign}{size:.2f}".replace("0.", ".", 1)
    if size < 9.95:
        return f"{sign}{size:.1f}"
    if size < 999.5:
        return f"{sign}{size:.0f}"
    return f"{sign}{size:.0e}".replace("e+0", "e").replace("e+", "e")


@dataclass(frozen=True)
class ReportView:
    """Rows (requirements), columns (scenarios with short keys: :func:`scenario_keys`) and the cell of each pair."""

    requirements: tuple[RequirementInfo, ...]
    scenarios: tuple[ScenarioResult, ...]
    keys: Mapping[str, str]
    cells: Mapping[tuple[str, str], Cell]

    def cell(self, requirement_id: str, scenario_id: str) -> Cell:
        return self.cells[requirement_id, scenario_id]

    def marked_key(self, scenario: ScenarioResult) -> str:
        """The scenario's key, ``*`` appended for a baseline scenario (``S4KQ*``)."""
        return self.keys[scenario.scenario_id] + ("*" if scenario.baseline else "")

    def failed(self) -> list[tuple[RequirementInfo, ScenarioResult, Verdict]]:
        """The verdict of every FAIL cell with its requirement and scenario, requirement-major."""
        found = []
        for r in self.requirements:
            for s in self.scenarios:
                cell = self.cell(r.id, s.scenario_id)
                if cell.status == FAIL and cell.verdict is not None:
                    found.append((r, s, cell.verdict))
        return found

    @functools.cached_property
    def requirement_status(self) -> dict[str, dict[str, str]]:
        """:func:`rollup`'s statuses, made once per view (the terminal, the page, results.json, ``not_exercised``
        all read them)."""
        return _rollup(self)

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
    keys = scenario_keys([s.scenario_id for s in results.scenarios], campaign=results.kind == "campaign")
    cells: dict[tuple[str, str], Cell] = {}
    for s in results.scenarios:
        by_req = {v.requirement_id: v for v in s.verdicts}
        for r in reqs:
            cells[r.id, s.scenario_id] = _cell(r, s, by_req.get(r.id))
    return ReportView(tuple(reqs), tuple(results.scenarios), keys, cells)


KEY_ALPHABET = "0123456789ABCDEFGHJKMNPQRSTVWXYZ"
"""Crockford's base 32 (no I, L, O, U: nothing to misread), the characters of a hashed scenario key."""
KEY_CHARS = 3
"""Characters of a scenario key after its ``S`` (32**3 = 32,768 keys; more only where two ids share them)."""
_CAMPAIGN_ID = re.compile(r"^.+-(\d+)$")


def scenario_key(scenario_id: str, chars: int = KEY_CHARS) -> str:
    """The scenario's key from its id alone: ``S`` and ``chars`` characters of the SHA-256 of its UTF-8 in base
    32 (``paper-slope20-indi`` -> the same key in every run and selection; a lone surrogate, which a hostile id
    may hold, encoded as is)."""
    number = int.from_bytes(hashlib.sha256(scenario_id.encode("utf-8", "surrogatepass")).digest(), "big")
    digits = []
    for _ in range(chars):
        number, digit = divmod(number, len(KEY_ALPHABET))
        digits.append(KEY_ALPHABET[digit])
    return "S" + "".join(digits)


def scenario_keys(scenario_ids: Sequence[str], *, campaign: bool = False) -> dict[str, str]:
    """The short column key of each scenario, from its id alone, so a scenario has the same key in every run and
    selection of its file and adding one moves no other key: :func:`scenario_key`, except that ids sharing a
    key (about 1 % of 25-scenario sets) all get one character more, until they differ. ``campaign``: a
    campaign's scenarios (``<name>-<index>``) are keyed by their draw index, ``#43``."""
    if campaign and all(_CAMPAIGN_ID.match(sid) for sid in scenario_ids):
        return {sid: f"#{int(_CAMPAIGN_ID.match(sid)[1])}" for sid in scenario_ids}
    keys: dict[str, str] = {}
    pending, chars = list(dict.fromkeys(scenario_ids)), KEY_CHARS
    while pending:
        sharing: dict[str, list[str]] = {}
        for sid in pending:
            sharing.setdefault(scenario_key(sid, chars), []).append(sid)
        keys |= {group[0]: key for key, group in sharing.items() if len(group) == 1}
        pending = [sid for group in sharing.values() if len(group) > 1 for sid in group]
        chars += 1
    return {sid: keys[sid] for sid in scenario_ids}


def plot_name(key: str, scenario_id: str) -> str:
    """The per-scenario plot's path in an output folder: ``plots/<key>_<scenario id>.png`` (a campaign's ``#43``
    as ``43``: a ``#`` would end a link's path)."""
    return f"plots/{safe_name(key)}_{safe_name(scenario_id)}.png"


def _cell(r: RequirementInfo, s: ScenarioResult, v: Verdict | None) -> Cell:
    if s.error is not None:
        return Cell(ERR, None, f"run errored: {s.error}")
    if v is None:
        tags = ", ".join(s.tags) or "none"
        return Cell(NA, None, f"not applicable: applies to {r.scope}; scenario tags {tags}")
    if v.unverifiable:
        return Cell(UNVERIFIABLE, v, f"unverifiable: {v.reason}")
    return Cell(PASS if v.passed else FAIL, v)


def not_exercised(view: ReportView) -> dict[str, list[str]]:
    """Requirements no scenario exercises (:func:`rollup`: not exercised by the non-baseline and the baseline
    scenarios; one whose scenarios errored is not evaluable, not unexercised), and scenarios no requirement
    applies to (errored ones excluded)."""
    completed = [s for s in view.scenarios if s.error is None]
    requirements = [rid for rid, st in rollup(view).items() if completed
                    and st["status"] == st["baseline_status"] == NOT_EXERCISED]  # fmt: skip
    scenarios = [s.scenario_id for s in completed if all(view.cell(r.id, s.scenario_id).status == NA
                                                           for r in view.requirements)]  # fmt: skip
    return {"requirements": requirements, "scenarios": scenarios}


VERIFIED, FAILED, NOT_EVALUABLE, NOT_EXERCISED = "verified", "failed", "not evaluable", "not exercised"
ROLLUP_STATUSES = (VERIFIED, FAILED, NOT_EVALUABLE, NOT_EXERCISED)
"""A requirement's status over a run, as Test Manager rolls results up: ``failed`` when a scenario's verdict
fails (a margin below 0, or none: no touchdown, a missing event: nothing passes vacuously), else ``not
evaluable`` when a scenario could not judge it (unverifiable: the controller lacks a signal it reads; ERR: the
run errored), else ``verified`` when a scenario shows it holding, else ``not exercised`` (no scenario it
applies to)."""


def rollup(view: ReportView) -> dict[str, dict[str, str]]:
    """Requirement id -> {"status", "baseline_status"}: its :data:`ROLLUP_STATUSES` over the non-baseline
    scenarios (what gates a run) and over the baseline ones, apart (a requirement not exercised by baseline
    scenarios, or when there are none, is ``not exercised`` there). Made once per view."""
    return view.requirement_status


def _rollup(view: ReportView) -> dict[str, dict[str, str]]:
    from ..monitors.requirements import applicable  # (the monitors: not at start-up, `run --json` needs none)

    out: dict[str, dict[str, str]] = {}
    for r in view.requirements:
        statuses = {}
        for key, baseline in (("status", False), ("baseline_status", True)):
            cells = [view.cell(r.id, s.scenario_id) for s in view.scenarios
                     if s.baseline == baseline and (s.error is None or applicable(r, s.tags))]  # fmt: skip
            cells = [c for c in cells if c.status != NA]
            if not cells:
                statuses[key] = NOT_EXERCISED
            elif any(c.status == FAIL for c in cells):
                statuses[key] = FAILED
            elif any(c.status in (UNVERIFIABLE, ERR) for c in cells):
                statuses[key] = NOT_EVALUABLE
            else:
                statuses[key] = VERIFIED
        out[r.id] = statuses
    return out


def rollup_counts(statuses: Mapping[str, Mapping[str, str]], key: str = "status") -> dict[str, int]:
    """How many requirements have each :data:`ROLLUP_STATUSES` (``key``: ``status`` or ``baseline_status``)."""
    return {name: sum(s[key] == name for s in statuses.values()) for name in ROLLUP_STATUSES}


def rollup_text(statuses: Mapping[str, Mapping[str, str]]) -> str:
    """``12 of 22 verified, 6 failed, 2 not evaluable, 2 not exercised`` (non-baseline scenarios)."""
    counts = rollup_counts(statuses)
    rest = ", ".join(f"{n} {name}" for name, n in counts.items() if name != VERIFIED)
    return f"{counts[VERIFIED]} of {len(statuses)} verified, {rest}"


def gates(requirement: RequirementInfo, scenario: ScenarioResult) -> bool:
    """True when a failure of ``requirement`` on ``scenario`` sets the exit code (a "must", not a baseline)."""
    return requirement.severity == "must" and not scenario.baseline


def errored_gating_scenarios(results: RunResults) -> list[str]:
    """Ids of the non-baseline scenarios whose run errored: their "must" requirements could not be shown."""
    return [s.scenario_id for s in results.scenarios if s.error is not None and not s.baseline]


def exit_code(results: RunResults) -> int:
    """0 when every "must" requirement holds on every non-baseline scenario (all of which ran), else 1; also 1 when
    every scenario errored (baseline ones included): a run that verified nothing never exits 0."""
    nothing_flew = bool(results.scenarios) and all(s.error is not None for s in results.scenarios)
    if results.gating_failures() or errored_gating_scenarios(results) or nothing_flew:
        return EXIT_FAILED
    return EXIT_OK


@dataclass(frozen=True)
class Summary:
    """The numbers every report leads with."""

    exit_code: int
    counts: Mapping[str, int]
    """Cells per status (PASS, FAIL, unverifiable, ERR, n/a)."""
    scenarios: int
    baseline_scenarios: int
    errored_scenarios: tuple[str, ...]
    gating_failures: tuple[Verdict, ...]
    errored_gating_scenarios: tuple[str, ...]

    @property
    def gating_count(self) -> int:
        """Gating failures plus non-baseline scenarios whose run errored."""
        return len(self.gating_failures) + len(self.errored_gating_scenarios)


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
