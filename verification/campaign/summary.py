"""The campaign summary: pass rates with Wilson 95 % intervals, margin distributions, worst scenarios, errors.

Computed from the streamed records alone (``results.jsonl``), so it can be rebuilt from a folder at any time.
A requirement's pass rate counts the completed scenarios it applies to (errored scenarios are counted apart:
their verdicts are not trusted); ``pass_rate_errors_as_failures`` is the conservative figure counting them as
failures. ``not_evaluable`` counts the failures without a margin (the event a metric needs never happened, a
non-finite value); every rate, table and histogram shows it beside the passes and the failures with a margin.
Worst scenarios follow :func:`~slopeland.verification.monitors.ranking.worst_first_key` (documented in
docs/campaigns.md): failures without a margin first, the run that ended earliest first among them, then the
smallest margins, ties by index. Each worst case carries its dispersed parameter values.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..monitors.ranking import worst_first_key
from ..reports.model import RequirementInfo
from .wilson import wilson_interval

__all__ = ["select_kept", "summarize_records", "verdicts_by_requirement", "worst_key"]

Pairs = list[tuple[Mapping[str, Any], Mapping[str, Any]]]
"""(record, verdict) pairs of one requirement, in record order."""


def worst_key(record: Mapping[str, Any], verdict: Mapping[str, Any]) -> tuple[int, float, int]:
    """The shared worst-first order of one verdict of one record (its margin, its run's end, its index)."""
    end_s = (record.get("events") or {}).get("end")
    return worst_first_key(verdict.get("margin"), end_s, int(record["index"]))


def verdicts_by_requirement(records: Sequence[Mapping[str, Any]]) -> dict[str, Pairs]:
    """The (record, verdict) pairs of the completed records (errored ones' verdicts are not trusted) by requirement
    id, in record order."""
    pairs: dict[str, Pairs] = {}
    for r in records:
        if r.get("error") is None:
            for v in r["verdicts"]:
                pairs.setdefault(v["requirement_id"], []).append((r, v))
    return pairs


def summarize_records(
    records: Sequence[Mapping[str, Any]],
    requirements_meta: Sequence[Any],
    replay: Callable[[int], str],
    worst_n: int = 5,
) -> dict[str, Any]:
    """The summary document (plain data, JSON-ready) of ``records`` sorted by index."""
    completed = [r for r in records if r.get("error") is None]
    errored = [r for r in records if r.get("error") is not None]
    infos = [RequirementInfo.of(req) for req in requirements_meta]
    must = [info.id for info in infos if info.severity == "must"]
    all_must = sum(all(v["passed"] for v in r["verdicts"] if v["requirement_id"] in must) for r in completed)
    reasons = Counter(_error_kind(r["error"]) for r in errored)
    pairs = verdicts_by_requirement(records)
    return {
        "scenarios": len(records),
        "completed": len(completed),
        "errored": len(errored),
        "all_must_passed": {
            "passed": all_must,
            "scenarios": len(completed),
            "pass_rate": all_must / len(completed) if completed else None,
            "wilson95": list(wilson_interval(all_must, len(completed))),
        },
        "requirements": [
            _requirement_row(info, pairs.get(info.id, []), len(errored), replay, worst_n) for info in infos
        ],
        "groups": group_pass_rates(records, requirements_meta),
        "error_kinds": dict(sorted(reasons.items())),
        "errors": [
            {"index": r["index"], "id": r["id"], "error": r["error"], "replay": replay(r["index"])} for r in errored
        ],
    }


def _requirement_row(info: RequirementInfo, verdicts: Pairs, errored: int, replay: Callable[[int], str],
                     worst_n: int) -> dict[str, Any]:  # fmt: skip
    """One requirement's pass rate (with and without errored scenarios), margins and worst scenarios."""
    n, k = len(verdicts), sum(bool(v["passed"]) for _, v in verdicts)
    margins = np.array([v["margin"] for _, v in verdicts if v["margin"] is not None], dtype=float)
    worst = sorted(verdicts, key=lambda rv: worst_key(*rv))[:worst_n]
    n_all = n + errored
    not_evaluable = sum(v["margin"] is None for _, v in verdicts)
    return {
        "id": info.id,
        "title": info.title,
        "severity": info.severity,
        "unit": info.unit,
        "scenarios": n,
        "passed": k,
        "failed": n - k,
        "failed_with_margin": n - k - not_evaluable,
        "not_evaluable": not_evaluable,
        "errored": errored,
        "pass_rate": k / n if n else None,
        "wilson95": list(wilson_interval(k, n)),
        "pass_rate_errors_as_failures": k / n_all if n_all else None,
        "wilson95_errors_as_failures": list(wilson_interval(k, n_all)),
        "margins": _margin_stats(margins),
        "worst": [
            {
                "index": r["index"],
                "id": r["id"],
                "margin": v["margin"],
                "passed": v["passed"],
                "reason": v["reason"],
                "end_s": (r.get("events") or {}).get("end"),
                "end_reason": (r.get("metrics") or {}).get("end_reason"),
                "values": r.get("values") or {},
                "replay": replay(r["index"]),
            }
            for r, v in worst
        ],
    }


def group_pass_rates(records: Sequence[Mapping[str, Any]], requirements_meta: Sequence[Any]) -> dict[str, Any]:
    """Joint pass rate of each requirement group (the requirement file's name, e.g. ``landing``, ``strict``) and of
    its "must" requirements: a landing counts as passed only when it completed and every verdict of the group
    passed; errored and not-evaluable landings count as failures (Wilson 95 % intervals). A group none of whose
    requirements applies to any completed landing (``estimation`` in a campaign of another controller) has no
    rate: it is left out, not counted as passed."""
    groups: dict[str, list[str]] = {}
    for req in requirements_meta:
        source = getattr(req, "source", None)
        if source:
            groups.setdefault(Path(source).stem, []).append(req)
    out: dict[str, Any] = {}
    for name, reqs in groups.items():
        for label, members in ((name, reqs), (f"{name} (must)", [r for r in reqs if r.severity == "must"])):
            ids = {r.id for r in members}
            if not ids or not any(v["requirement_id"] in ids for r in records for v in r["verdicts"] or ()):
                continue
            passed = sum(
                r.get("error") is None and all(v["passed"] for v in r["verdicts"] if v["requirement_id"] in ids)
                for r in records
            )
            n = len(records)
            rate = passed / n if n else None
            out[label] = {"requirements": sorted(ids), "passed": passed, "scenarios": n, "pass_rate": rate,
                          "wilson95": list(wilson_interval(passed, n))}  # fmt: skip
    return out


def _error_kind(error: str) -> str:
    for kind in ("worker crashed", "timed out", "FMI error", "invalid", "cancelled"):
        if error.startswith(kind):
            return kind
    return error.split(":", 1)[0][:60]


def _margin_stats(margins: np.ndarray) -> dict[str, float | int | None]:
    if margins.size == 0:
        return {"count": 0, "min": None, "p05": None, "median": None, "p95": None, "max": None, "mean": None}
    p05, p50, p95 = np.percentile(margins, [5, 50, 95])
    return {
        "count": int(margins.size),
        "min": float(margins.min()),
        "p05": float(p05),
        "median": float(p50),
        "p95": float(p95),
        "max": float(margins.max()),
        "mean": float(margins.mean()),
    }


def select_kept(records: Sequence[Mapping[str, Any]], keep_worst: int, keep_failures: int) -> list[int]:
    """Indices to re-simulate with full traces: the ``keep_worst`` smallest margins of every requirement and up
    to ``keep_failures`` failed scenarios (worst margin first). Errored scenarios are not re-run."""
    completed = [r for r in records if r.get("error") is None]
    kept: set[int] = set()
    for pairs in verdicts_by_requirement(records).values():
        kept.update(r["index"] for r, _ in sorted(pairs, key=lambda p: worst_key(*p))[:keep_worst])
    failed = [min(worst_key(r, v) for v in r["verdicts"] if not v["passed"])
              for r in completed if any(not v["passed"] for v in r["verdicts"])]  # fmt: skip
    kept.update(key[-1] for key in sorted(failed)[:keep_failures])  # the key ends with the index
    return sorted(kept)
