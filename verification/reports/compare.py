"""Compare two runs (``slopeland compare BASE NEW``, ``slopeland verify --against BASE``): what changed.

Inputs are ``results.json`` files (of ``slopeland verify`` or of a campaign) or a campaign's ``summary.json``.
Pairs are matched by (requirement id, scenario id), never by the positional ``S01`` keys:

- **new failure**: a pair whose cell fails in NEW (every status with ``failing`` in
  :data:`~slopeland.verification.reports.model.STATUSES`: FAIL, ERR) that did not fail in BASE or was not there;
- **fixed failure**: a pair that failed in BASE and is in NEW without failing;
- **margin change**: a pair with a margin in both whose margin moved by more than ``tolerance`` (default
  :data:`DEFAULT_TOLERANCE`) times the requirement's threshold (``threshold`` in results.json), or times the
  larger of the two margins' magnitudes when the requirement has no threshold (a fixed failure is listed as
  one, not again as a margin change); margins in two units (a duration check's before results.json 1.3 counted
  seconds) are not compared, and listed as such;
- scenarios and requirements added or removed.

Exit code: 1 when NEW has a gating failure (a failing cell of a "must" requirement on a non-baseline scenario
of NEW) that BASE did not have, else 0. Campaigns are compared by pass rate per requirement too (passed over
evaluated landings, Wilson 95 % intervals, the interval function is passed in): a change is flagged when the
intervals do not overlap, and the exit code is 1 when a "must" requirement's rate is flagged lower (single
landings always move when a dispersion or controller changes, so the pair lists are informative there).
Bad input (not a results.json or summary.json, unsupported schema, a campaign against a verify run) raises
:class:`~slopeland.errors.ConfigError`: exit 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from slopeland.errors import EXIT_FAILED, EXIT_OK, ConfigError

from .model import FAIL, PASS, STATUSES, format_margin
from .results_json import SCHEMA_VERSION
from .signal_compare import (
    MissingTrace,
    SignalDiff,
    SignalTolerance,
    compare_signals,
    configuration_changes,
)

__all__ = ["DEFAULT_TOLERANCE", "Comparison", "RunDoc", "compare_runs", "comparison_text", "load_run",
           "load_verify_run", "rate_text", "run_comparison"]  # fmt: skip

DEFAULT_TOLERANCE = 0.05
"""Default margin tolerance: 5 % of each requirement's threshold."""
SUPPORTED_SCHEMA = SCHEMA_VERSION.split(".")[0]
"""The results.json major version compare reads."""
Interval = Callable[[int, int], tuple[float, float]]


@dataclass(frozen=True)
class Pair:
    """One (requirement, scenario) cell of a run as compare sees it."""

    status: str
    margin: float | None
    unit: str
    gating: bool
    reason: str


@dataclass
class RunDoc:
    """A loaded run: kind ("verify" or "campaign"), its pairs and requirements; rates for campaign summaries."""

    path: str
    kind: str
    requirements: dict[str, dict[str, Any]]
    scenarios: list[str]
    pairs: dict[tuple[str, str], Pair] = field(default_factory=dict)
    rates: dict[str, tuple[int, int]] = field(default_factory=dict)
    """Requirement id -> (passed, evaluated) for campaigns."""
    campaign: dict[str, Any] = field(default_factory=dict)
    """A campaign's ``name`` and ``spec_identity`` (empty when the file does not say: before results.json 1.3)."""
    traces: dict[str, Path | None] = field(default_factory=dict)
    """Scenario id -> its trace file (None: not kept), for the signal comparison."""
    settings: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Scenario id -> its settings as flown (results.json's ``scenario``), for the configuration differences."""
    fmu_sha256: str | None = None


def load_run(path: str | Path) -> RunDoc:
    """Read a results.json or summary.json; ConfigError (one line naming the file) for anything else."""
    from ..validation import RESULTS_LIMIT, read_json

    path = Path(path)
    doc = read_json(path, ConfigError, "results file", RESULTS_LIMIT)  # bounded, regular file, nesting checked
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: not a slopeland results.json or summary.json (top level is not an object)")
    if "all_must_passed" in doc and isinstance(doc.get("requirements"), list):
        return _summary_doc(path, doc)
    version = doc.get("schema_version")
    if version is None or not isinstance(doc.get("scenarios"), list):
        raise ConfigError(f"{path}: not a slopeland results.json or summary.json (no schema_version/scenarios)")
    if str(version).split(".")[0] != SUPPORTED_SCHEMA:
        raise ConfigError(f"{path}: schema_version {version} is not supported (expected {SUPPORTED_SCHEMA}.x)")
    try:
        return _results_doc(path, doc)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ConfigError(f"{path}: malformed results.json ({type(exc).__name__}: {exc})") from None


def load_verify_run(path: str | Path, flag: str) -> RunDoc:
    """A verify run's results.json given to ``flag`` (``--against``), checked before anything flies: another
    kind of run is refused with one line."""
    base = load_run(path)
    if base.kind != "verify":
        raise ConfigError(f"{flag} {path}: a {base.kind} run; verify compares with a verify run's results.json")
    return base


def _kind(doc: Mapping[str, Any]) -> str:
    if "kind" in doc:
        return str(doc["kind"])
    argv = (doc.get("provenance") or {}).get("command_line") or []
    return "campaign" if len(argv) > 1 and argv[1] == "campaign" else "verify"


def _results_doc(path: Path, doc: Mapping[str, Any]) -> RunDoc:
    requirements = {str(r["id"]): dict(r) for r in doc["requirements"]}
    provenance = doc.get("provenance") or {}
    run = RunDoc(str(path), _kind(doc), requirements, [str(s["id"]) for s in doc["scenarios"]],
                 campaign=_campaign_of(provenance.get("campaign")),
                 fmu_sha256=provenance.get("fmu_sha256"))  # fmt: skip
    for s in doc["scenarios"]:
        trace = s.get("trace")
        run.traces[str(s["id"])] = path.parent / trace if isinstance(trace, str) else None
        run.settings[str(s["id"])] = dict(s.get("scenario") or {})
        verdicts = {v["requirement_id"]: v for v in s["verdicts"]}
        for rid, status in s["cells"].items():
            run.pairs[rid, str(s["id"])] = _pair(str(status), verdicts.get(rid) or {}, requirements.get(rid, {}), s)
    if run.kind == "campaign":
        run.rates = _rates(requirements, run.pairs)
    return run


def _rates(requirements: Mapping[str, Any], pairs: Mapping[tuple[str, str], Pair]) -> dict[str, tuple[int, int]]:
    """Requirement id -> (PASS cells, PASS or FAIL cells), counted in one pass over the pairs."""
    counts = {rid: [0, 0] for rid in requirements}
    for (rid, _), pair in pairs.items():
        if rid in counts and pair.status in (PASS, FAIL):
            counts[rid][0] += pair.status == PASS
            counts[rid][1] += 1
    return {rid: (passed, evaluated) for rid, (passed, evaluated) in counts.items()}


def _pair(status: str, verdict: Mapping[str, Any], requirement: Mapping[str, Any], scenario: Mapping[str, Any]) -> Pair:
    margin = verdict.get("margin")
    must = requirement.get("severity", verdict.get("severity")) == "must"
    return Pair(
        status=status,
        margin=None if margin is None else float(margin),
        unit=str(verdict.get("unit", requirement.get("unit", ""))),
        gating=must and not scenario["baseline"],
        reason=str(verdict.get("reason") or scenario.get("error") or ""),
    )


def _summary_doc(path: Path, doc: Mapping[str, Any]) -> RunDoc:
    try:
        rows = {str(r["id"]): r for r in doc["requirements"]}
        rates = {rid: (int(r["passed"]), int(r["scenarios"])) for rid, r in rows.items()}
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ConfigError(f"{path}: malformed summary.json ({type(exc).__name__}: {exc})") from None
    requirements = {rid: {"id": rid, "severity": r.get("severity", ""), "unit": r.get("unit", "")}
                    for rid, r in rows.items()}  # fmt: skip
    return RunDoc(str(path), "campaign", requirements, [], rates=rates, campaign=_campaign_of(doc.get("campaign")))


def _campaign_of(table: Any) -> dict[str, Any]:
    """``name`` and ``spec_identity`` of a campaign table (summary.json's, or results.json's provenance)."""
    if not isinstance(table, Mapping):
        return {}
    return {key: str(table[key]) for key in ("name", "spec_identity") if table.get(key) is not None}


@dataclass(frozen=True)
class PairChange:
    """A pair whose outcome or margin changed between BASE and NEW."""

    requirement_id: str
    scenario_id: str
    base_status: str | None
    new_status: str | None
    base_margin: float | None
    new_margin: float | None
    unit: str
    gating: bool
    reason: str
    tolerance: float | None = None


@dataclass(frozen=True)
class RateChange:
    """One requirement's campaign pass rate in BASE and NEW with their Wilson 95 % intervals."""

    requirement_id: str
    severity: str
    base: tuple[int, int]
    new: tuple[int, int]
    base_interval: tuple[float, float]
    new_interval: tuple[float, float]

    @property
    def flagged(self) -> bool:
        """The intervals do not overlap."""
        return self.new_interval[1] < self.base_interval[0] or self.new_interval[0] > self.base_interval[1]

    @property
    def worse(self) -> bool:
        return self.flagged and self.new_interval[1] < self.base_interval[0]

    @property
    def delta_pp(self) -> float | None:
        """NEW's pass rate less BASE's [percentage points] (None when either evaluated nothing)."""
        (bp, bn), (np_, nn) = self.base, self.new
        return None if not bn or not nn else 100.0 * (np_ / nn - bp / bn)

    @property
    def direction(self) -> str:
        """``up`` / ``down`` when the intervals do not overlap, else ``same`` (within the Wilson intervals)."""
        return ("down" if self.worse else "up") if self.flagged else "same"


@dataclass
class Comparison:
    """Everything compare reports, and its exit code."""

    base: str
    new: str
    kind: str
    tolerance: float
    new_failures: list[PairChange] = field(default_factory=list)
    fixed_failures: list[PairChange] = field(default_factory=list)
    margin_changes: list[PairChange] = field(default_factory=list)
    scenarios_added: list[str] = field(default_factory=list)
    scenarios_removed: list[str] = field(default_factory=list)
    requirements_added: list[str] = field(default_factory=list)
    requirements_removed: list[str] = field(default_factory=list)
    rates: list[RateChange] = field(default_factory=list)
    units_changed: dict[str, list[str]] = field(default_factory=dict)
    """Requirement id -> [BASE unit, NEW unit] where the margins are in different units (a duration check of
    before results.json 1.3 counted seconds): their margins are not compared."""
    signal_tolerance: dict[str, Any] = field(default_factory=dict)
    signals: list[SignalDiff] = field(default_factory=list)
    """The key signals of the changed pairs, BASE against NEW (:mod:`.signal_compare`; verify runs)."""
    signals_missing: list[MissingTrace] = field(default_factory=list)
    configuration: list[dict[str, Any]] = field(default_factory=list)
    """What differs in the configuration behind the changed pairs (:func:`.signal_compare.configuration_changes`)."""

    @property
    def changed_pairs(self) -> list[tuple[str, str]]:
        """(requirement, scenario) of every new failure, fixed failure and margin change, once each."""
        changes = (*self.new_failures, *self.fixed_failures, *self.margin_changes)
        return list(dict.fromkeys((c.requirement_id, c.scenario_id) for c in changes))

    @property
    def exit_code(self) -> int:
        if self.kind == "campaign":
            bad = any(r.worse and r.severity == "must" for r in self.rates)
        else:
            bad = any(change.gating for change in self.new_failures)
        return EXIT_FAILED if bad else EXIT_OK

    def to_dict(self) -> dict[str, Any]:
        doc = asdict(self)
        doc["rates"] = [asdict(r) | {"flagged": r.flagged, "worse": r.worse, "delta_pp": r.delta_pp,
                                     "direction": r.direction} for r in self.rates]  # fmt: skip
        return {"exit_code": self.exit_code, **doc}


def compare_runs(base: RunDoc, new: RunDoc, *, tolerance: float = DEFAULT_TOLERANCE,
                 interval: Interval) -> Comparison:  # fmt: skip
    """Compare ``new`` with ``base`` (``interval``: the Wilson interval of the campaign pass rates)."""
    if base.kind != new.kind:
        raise ConfigError(f"{new.path}: a {new.kind} run cannot be compared with the {base.kind} run {base.path}")
    _same_draws(base, new)
    if not tolerance >= 0:
        raise ConfigError(f"--tolerance: must be >= 0 (got {tolerance})")
    result = Comparison(base.path, new.path, new.kind, tolerance)
    base_scenarios, new_scenarios = set(base.scenarios), set(new.scenarios)
    result.scenarios_added = [s for s in new.scenarios if s not in base_scenarios]
    result.scenarios_removed = [s for s in base.scenarios if s not in new_scenarios]
    result.requirements_added = [r for r in new.requirements if r not in base.requirements]
    result.requirements_removed = [r for r in base.requirements if r not in new.requirements]
    for key, after in new.pairs.items():
        before = base.pairs.get(key)
        _classify(result, key, before, after, _tolerance(new.requirements.get(key[0], {}), tolerance))
    for key, before in base.pairs.items():
        after = new.pairs.get(key)
        if after is not None and _fails(before.status) and not _fails(after.status):
            result.fixed_failures.append(_change(key, before, after))
    if new.kind == "campaign":
        result.rates = [_rate(rid, base, new, interval) for rid in new.rates if rid in base.rates]
    return result


def _same_draws(base: RunDoc, new: RunDoc) -> None:
    """Two campaigns are compared landing by landing, draw index by draw index: refuse two different specs (one
    line), whose draws differ (files that do not name their spec, before results.json 1.3, are compared)."""
    a, b = base.campaign.get("spec_identity"), new.campaign.get("spec_identity")
    if a and b and a != b:
        raise ConfigError(
            f"{new.path}: campaign {new.campaign.get('name', '?')} (spec identity {b[:12]}) is not the campaign "
            f"{base.campaign.get('name', '?')} of {base.path} (spec identity {a[:12]}): compare matches their "
            "landings by draw index, so both must fly the same spec's draws"
        )


def run_comparison(
    base: RunDoc,
    new: RunDoc,
    out: Path | None,
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    interval: Interval,
    signals: SignalTolerance | None = None,
    claim: Callable[[list[str]], None] | None = None,
    compared: Comparison | None = None,
) -> tuple[Comparison, str, tuple[Path, Path] | None]:
    """:func:`compare_runs` (``compared``: its result, when the caller has it already), the changed pairs' signals
    and configuration (verify runs; ``signals``: their tolerance, the default when None; with ``out`` and the
    output folder's ``claim``, their overlays drawn into ``out/signals/``, each claimed first), then
    compare.json/html written into ``out`` (not when None) by
    :func:`~slopeland.verification.reports.compare_html.write_comparison`.

    Returns the comparison, its terminal table (:func:`comparison_text`) and the paths written (None without out).
    """
    from .compare_html import write_comparison  # it imports this module

    comparison = compared or compare_runs(base, new, tolerance=tolerance, interval=interval)
    if comparison.kind == "verify":
        signals = signals or SignalTolerance()
        comparison.signal_tolerance = asdict(signals)
        comparison.signals, comparison.signals_missing = compare_signals(
            comparison.changed_pairs, base, new, signals, out if claim is not None else None, claim
        )
        comparison.configuration = configuration_changes(comparison.changed_pairs, base, new)
    written = None if out is None else write_comparison(out, comparison)
    return comparison, comparison_text(comparison), written


def _fails(status: str | None) -> bool:
    return status in STATUSES and STATUSES[status].failing


def _tolerance(requirement: Mapping[str, Any], fraction: float) -> float | None:
    threshold = requirement.get("threshold")
    return None if threshold is None else fraction * abs(float(threshold))


def _change(key: tuple[str, str], before: Pair | None, after: Pair, tolerance: float | None = None) -> PairChange:
    return PairChange(key[0], key[1], None if before is None else before.status, after.status,
                      None if before is None else before.margin, after.margin, after.unit or (before.unit if before
                      else ""), after.gating, after.reason, tolerance)  # fmt: skip


def _classify(result: Comparison, key: tuple[str, str], before: Pair | None, after: Pair,
              tolerance: float | None) -> None:  # fmt: skip
    if _fails(after.status) and (before is None or not _fails(before.status)):
        result.new_failures.append(_change(key, before, after))
        return
    if before is None or before.margin is None or after.margin is None:
        return
    if _fails(before.status) and not _fails(after.status):  # a fixed failure: listed as one, not twice
        return
    if before.unit != after.unit:  # margins in two units: no difference to take
        result.units_changed.setdefault(key[0], [before.unit, after.unit])
        return
    limit = tolerance if tolerance is not None else result.tolerance * max(abs(before.margin), abs(after.margin))
    if abs(after.margin - before.margin) > limit and math.isfinite(after.margin - before.margin):
        result.margin_changes.append(_change(key, before, after, limit))


def _rate(rid: str, base: RunDoc, new: RunDoc, interval: Interval) -> RateChange:
    b, n = base.rates[rid], new.rates[rid]
    severity = str(new.requirements.get(rid, {}).get("severity", ""))
    return RateChange(rid, severity, b, n, interval(*b), interval(*n))


def _pair_line(c: PairChange) -> str:
    def side(status: str | None, margin: float | None) -> str:
        if status is None:
            return "(absent)"
        return status if margin is None else f"{status} {format_margin(margin)}"

    gate = "  [gating]" if c.gating and _fails(c.new_status) else ""
    return f"  {c.requirement_id:<12} {c.scenario_id:<32} {side(c.base_status, c.base_margin)} -> " \
           f"{side(c.new_status, c.new_margin)} {c.unit}{gate}"  # fmt: skip


def comparison_text(c: Comparison, limit: int = 40) -> str:
    """The terminal table: new failures, fixed failures, margin changes, added/removed, rates, exit code."""
    lines = [f"compare {c.base} -> {c.new} ({c.kind}; tolerance {100 * c.tolerance:g} % of each threshold)"]
    for title, changes in (("new failures", c.new_failures), ("fixed failures", c.fixed_failures),
                           ("margin changes beyond tolerance", c.margin_changes)):  # fmt: skip
        lines.append(f"{title} ({len(changes)}):" + ("" if changes else " none"))
        lines += [_pair_line(change) for change in changes[:limit]]
        if len(changes) > limit:
            lines.append(f"  ... and {len(changes) - limit} more (all in compare.json)")
    for title, names in (("scenarios added", c.scenarios_added), ("scenarios removed", c.scenarios_removed),
                         ("requirements added", c.requirements_added),
                         ("requirements removed", c.requirements_removed)):  # fmt: skip
        if names:
            lines.append(f"{title} ({len(names)}): {', '.join(names[:limit])}" + (" ..." if len(names) > limit else ""))
    if c.units_changed:
        lines.append(
            f"margins not compared, their units differ ({len(c.units_changed)}): "
            + ", ".join(f"{rid} {a or '-'} -> {b or '-'}" for rid, (a, b) in c.units_changed.items())
        )
    if c.rates:
        lines.append("pass rates (Wilson 95 %; * = intervals do not overlap):")
        for r in c.rates:
            flag = "*" if r.flagged else " "
            delta = "" if r.delta_pp is None else f"  {r.delta_pp:+.1f} pp, {r.direction}"
            lines.append(f" {flag}{r.requirement_id:<12} {r.severity:<6} {rate_text(r.base, r.base_interval)} -> "
                         f"{rate_text(r.new, r.new_interval)}{delta}")  # fmt: skip
    lines += _signal_lines(c, limit)
    lines.append(f"Exit {c.exit_code}: " + comparison_meaning(c))
    return "\n".join(lines)


def _signal_lines(c: Comparison, limit: int) -> list[str]:
    """The changed pairs' signals (largest difference, within the band or not) and configuration differences."""
    if c.kind != "verify" or not c.changed_pairs:
        return []
    outside = sum(not d.within for d in c.signals)
    lines = [f"signals of the changed pairs ({len(c.signals)}, {outside} outside atol + rtol |BASE|):"]
    for d in c.signals[:limit]:
        where = f"{d.max_abs_diff:.4g} {d.unit} at t = {d.t_s:.3g} s, {'within' if d.within else 'OUTSIDE'}"
        lines.append(f"  {d.requirement_id:<12} {d.scenario_id:<32} {d.signal:<14} largest |NEW - BASE| {where}")
    lines += [f"  {m.requirement_id:<12} {m.scenario_id:<32} no signal comparison: {m.missing} kept no trace"
              for m in c.signals_missing[:limit]]  # fmt: skip
    if c.configuration:
        lines.append(f"configuration differences behind them ({len(c.configuration)}):")
        lines += [f"  {x['what']}: {x['base']!r} -> {x['new']!r}" for x in c.configuration[:limit]]
    return lines


def rate_text(counts: tuple[int, int], ci: tuple[float, float]) -> str:
    passed, n = counts
    rate = "n/a" if n == 0 else f"{100 * passed / n:.1f} %"
    return f"{passed}/{n} {rate} [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def comparison_meaning(c: Comparison) -> str:
    if c.kind == "campaign":
        worse = [r.requirement_id for r in c.rates if r.worse and r.severity == "must"]
        return f"must pass rate significantly lower for {', '.join(worse)}" if worse else "no must pass rate dropped"
    gating = sum(change.gating for change in c.new_failures)
    return f"NEW has {gating} gating failure(s) BASE did not have" if gating else "no new gating failure"
