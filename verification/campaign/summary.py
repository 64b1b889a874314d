"""The campaign summary: pass rates with Wilson 95 % intervals, margin distributions, worst scenarios, errors.

Computed from the streamed records alone (``results.jsonl``), so it can be rebuilt from a folder at any time.
A requirement's pass rate counts the completed scenarios it applies to (errored scenarios are counted apart:
their verdicts are not trusted); ``pass_rate_errors_as_failures`` is the conservative figure counting them as
failures. Worst scenarios are those with the smallest margins (margin not evaluable counts as the worst).
"""

from __future__ import annotations

import html
import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.verification.campaign.wilson import wilson_interval
from slopeland.verification.reports.model import RequirementInfo, safe_name

__all__ = ["select_kept", "summarize_records", "write_campaign_html", "write_histograms"]


def _margin_key(verdict: Mapping[str, Any]) -> float:
    margin = verdict.get("margin")
    return -math.inf if margin is None else float(margin)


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
    rows = []
    for info in infos:
        verdicts = [(r, v) for r in completed for v in r["verdicts"] if v["requirement_id"] == info.id]
        n, k = len(verdicts), sum(bool(v["passed"]) for _, v in verdicts)
        margins = np.array([v["margin"] for _, v in verdicts if v["margin"] is not None], dtype=float)
        worst = sorted(verdicts, key=lambda rv: (_margin_key(rv[1]), rv[0]["index"]))[:worst_n]
        n_all = n + len(errored)
        rows.append(
            {
                "id": info.id,
                "title": info.title,
                "severity": info.severity,
                "unit": info.unit,
                "scenarios": n,
                "passed": k,
                "failed": n - k,
                "errored": len(errored),
                "pass_rate": k / n if n else None,
                "wilson95": list(wilson_interval(k, n)),
                "pass_rate_errors_as_failures": k / n_all if n_all else None,
                "wilson95_errors_as_failures": list(wilson_interval(k, n_all)),
                "margins": _margin_stats(margins),
                "not_evaluable": sum(v["margin"] is None for _, v in verdicts),
                "worst": [
                    {
                        "index": r["index"],
                        "id": r["id"],
                        "margin": v["margin"],
                        "passed": v["passed"],
                        "reason": v["reason"],
                        "replay": replay(r["index"]),
                    }
                    for r, v in worst
                ],
            }
        )
    must = [info.id for info in infos if info.severity == "must"]
    all_must = sum(all(v["passed"] for v in r["verdicts"] if v["requirement_id"] in must) for r in completed)
    reasons = Counter(_error_kind(r["error"]) for r in errored)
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
        "requirements": rows,
        "error_kinds": dict(sorted(reasons.items())),
        "errors": [
            {"index": r["index"], "id": r["id"], "error": r["error"], "replay": replay(r["index"])} for r in errored
        ],
    }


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
    requirement_ids = sorted({v["requirement_id"] for r in completed for v in r["verdicts"]})
    for rid in requirement_ids:
        pairs = [(v, r["index"]) for r in completed for v in r["verdicts"] if v["requirement_id"] == rid]
        kept.update(i for _, i in sorted(pairs, key=lambda p: (_margin_key(p[0]), p[1]))[:keep_worst])
    failed = [
        (min(_margin_key(v) for v in r["verdicts"] if not v["passed"]), r["index"])
        for r in completed
        if any(not v["passed"] for v in r["verdicts"])
    ]
    kept.update(i for _, i in sorted(failed)[:keep_failures])
    return sorted(kept)


def write_histograms(
    out_dir: str | Path, records: Sequence[Mapping[str, Any]], summary: Mapping[str, Any]
) -> dict[str, Path]:
    """One PNG per requirement with margins: the margin histogram, the pass/fail boundary at 0; id -> path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    for row in summary["requirements"]:
        margins = [
            v["margin"]
            for r in records
            if r.get("error") is None
            for v in r["verdicts"]
            if v["requirement_id"] == row["id"] and v["margin"] is not None
        ]
        if not margins:
            continue
        fig = Figure(figsize=(6.0, 3.2), dpi=90)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        values = np.asarray(margins, dtype=float)
        ax.hist(values[values >= 0], bins=40, range=_range(values), color="#4c9a4c", label="pass")
        ax.hist(values[values < 0], bins=40, range=_range(values), color="#c23b3b", label="fail")
        ax.axvline(0.0, color="k", lw=1.0)
        lo, hi = row["wilson95"]
        rate = row["pass_rate"]
        rate_text = "n/a" if rate is None else f"{100 * rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
        ax.set_title(f"{row['id']}: pass {rate_text} of {row['scenarios']}", fontsize=10)
        ax.set_xlabel(f"margin [{row['unit']}]" if row["unit"] else "margin")
        ax.set_ylabel("scenarios")
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"{safe_name(row['id'])}.png"
        fig.savefig(path)
        paths[row["id"]] = path
    return paths


def _range(values: np.ndarray) -> tuple[float, float]:
    lo, hi = float(values.min()), float(values.max())
    if lo == hi:
        lo, hi = lo - 0.5, hi + 0.5
    return min(lo, 0.0), max(hi, 0.0)


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f} %"


def write_campaign_html(path: str | Path, summary: Mapping[str, Any], meta: Mapping[str, Any],
                        histograms: Mapping[str, Path], report_link: str | None) -> Path:  # fmt: skip
    """``campaign.html``: pass rates with intervals, histograms, worst scenarios with replay commands, errors."""
    path = Path(path)
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>campaign {e(str(meta['name']))}</title>",
        "<style>body{font:14px/1.45 system-ui,sans-serif;margin:1.5em auto;max-width:1300px;color:#222}"
        "table{border-collapse:collapse;margin:.4em 0 1em}th,td{border:1px solid #ccc;padding:2px 6px;"
        "text-align:left;vertical-align:top}th{background:#f2f2f2}td.num{text-align:right}"
        "code{background:#f6f6f6;padding:0 3px}img{max-width:100%;border:1px solid #ddd}</style></head><body>",
        f"<h1>Campaign {e(str(meta['name']))}</h1>",
        f"<p>{e(str(meta.get('description', '')))}</p>",
        f"<p>{summary['scenarios']} scenarios: {summary['completed']} completed, {summary['errored']} errored. "
        f"Every must requirement held on {summary['all_must_passed']['passed']} of "
        f"{summary['all_must_passed']['scenarios']} completed scenarios "
        f"({_pct(summary['all_must_passed']['pass_rate'])}, Wilson 95 % "
        f"[{_pct(summary['all_must_passed']['wilson95'][0])}, {_pct(summary['all_must_passed']['wilson95'][1])}]).</p>",
    ]
    if report_link:
        parts.append(f"<p>Failures and worst cases with traces and plots: <a href='{e(report_link)}'>report</a>.</p>")
    parts.append("<h2>Pass rates</h2><table><tr><th>requirement</th><th>severity</th><th>passed</th>"
                 "<th>pass rate</th><th>Wilson 95 %</th><th>errored</th><th>margin min / median</th></tr>")  # fmt: skip
    for row in summary["requirements"]:
        m = row["margins"]
        margin_text = "n/a" if m["count"] == 0 else f"{m['min']:+.4g} / {m['median']:+.4g} {row['unit']}"
        lo, hi = row["wilson95"]
        parts.append(
            f"<tr><td><a href='#{e(safe_name(row['id']))}'>{e(row['id'])}</a> {e(row['title'])}</td>"
            f"<td>{e(row['severity'])}</td><td class='num'>{row['passed']}/{row['scenarios']}</td>"
            f"<td class='num'>{_pct(row['pass_rate'])}</td><td class='num'>[{_pct(lo)}, {_pct(hi)}]</td>"
            f"<td class='num'>{row['errored']}</td><td class='num'>{e(margin_text)}</td></tr>"
        )
    parts.append("</table><h2>Requirements: margins and worst scenarios</h2>")
    for row in summary["requirements"]:
        parts.append(f"<h3 id='{e(safe_name(row['id']))}'>{e(row['id'])}: {e(row['title'])}</h3>")
        if row["id"] in histograms:
            rel = histograms[row["id"]].relative_to(path.parent).as_posix()
            parts.append(f"<img src='{e(rel)}' alt='margin histogram of {e(row['id'])}'>")
        parts.append("<table><tr><th>index</th><th>margin</th><th>reason</th><th>replay</th></tr>")
        for w in row["worst"]:
            margin = "n/a" if w["margin"] is None else f"{w['margin']:+.6g} {row['unit']}"
            parts.append(
                f"<tr><td class='num'>{w['index']}</td><td class='num'>{e(margin)}</td><td>{e(w['reason'])}</td>"
                f"<td><code>{e(w['replay'])}</code></td></tr>"
            )
        parts.append("</table>")
    parts.append(f"<h2>Errored scenarios ({summary['errored']})</h2>")
    if summary["errors"]:
        kinds = ", ".join(f"{k}: {n}" for k, n in summary["error_kinds"].items())
        parts.append(f"<p>{e(kinds)}</p><table><tr><th>index</th><th>error</th><th>replay</th></tr>")
        for err in summary["errors"][:200]:
            parts.append(
                f"<tr><td class='num'>{err['index']}</td><td>{e(err['error'])}</td>"
                f"<td><code>{e(err['replay'])}</code></td></tr>"
            )
        parts.append("</table>")
    parts.append("</body></html>\n")
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
