"""The campaign's own report: ``campaign.html`` (pass rates, histograms, worst scenarios, errors) and histograms.

Drawn from the summary document (:func:`~slopeland.verification.campaign.summary.summarize_records`) and the
records; no pyplot (Agg canvas).
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.verification.reports.model import safe_name

__all__ = ["write_campaign_html", "write_histograms"]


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
    images = {rid: p.relative_to(path.parent).as_posix() for rid, p in histograms.items()}
    parts = [
        *_head(summary, meta, report_link),
        *_pass_rates(summary),
        *_requirement_sections(summary, images),
        *_errors(summary),
        "</body></html>\n",
    ]
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


_STYLE = (
    "<style>body{font:14px/1.45 system-ui,sans-serif;margin:1.5em auto;max-width:1300px;color:#222}"
    "table{border-collapse:collapse;margin:.4em 0 1em}th,td{border:1px solid #ccc;padding:2px 6px;"
    "text-align:left;vertical-align:top}th{background:#f2f2f2}td.num{text-align:right}"
    "code{background:#f6f6f6;padding:0 3px}img{max-width:100%;border:1px solid #ddd}</style>"
)


def _head(summary: Mapping[str, Any], meta: Mapping[str, Any], report_link: str | None) -> list[str]:
    e = html.escape
    must = summary["all_must_passed"]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>campaign {e(str(meta['name']))}</title>",
        _STYLE + "</head><body>",
        f"<h1>Campaign {e(str(meta['name']))}</h1>",
        *_partial(meta.get("partial")),
        f"<p>{e(str(meta.get('description', '')))}</p>",
        f"<p>{summary['scenarios']} scenarios: {summary['completed']} completed, {summary['errored']} errored. "
        f"Every must requirement held on {must['passed']} of {must['scenarios']} completed scenarios "
        f"({_pct(must['pass_rate'])}, Wilson 95 % [{_pct(must['wilson95'][0])}, {_pct(must['wilson95'][1])}]).</p>",
    ]
    for name, group in summary.get("groups", {}).items():
        lo, hi = group["wilson95"]
        parts.append(f"<p>Jointly, all of <code>{e(name)}</code>: {group['passed']} of {group['scenarios']} "
                     f"({_pct(group['pass_rate'])}, Wilson 95 % [{_pct(lo)}, {_pct(hi)}]; errored and "
                     "not-evaluable landings count as failures).</p>")  # fmt: skip
    if report_link:
        parts.append(f"<p>Failures and worst cases with traces and plots: <a href='{e(report_link)}'>report</a>.</p>")
    return parts


def _partial(reason: str | None) -> list[str]:
    """The partial-run line (an interrupted campaign), or nothing."""
    return [f"<p style='background:#fff1c9'><strong>PARTIAL</strong>: {html.escape(reason)}.</p>"] if reason else []


def _pass_rates(summary: Mapping[str, Any]) -> list[str]:
    e = html.escape
    parts = ["<h2>Pass rates</h2><table><tr><th>requirement</th><th>severity</th><th>passed</th>"
             "<th>pass rate</th><th>Wilson 95 %</th><th>errored</th><th>margin min / median</th></tr>"]  # fmt: skip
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
    parts.append("</table>")
    return parts


def _requirement_sections(summary: Mapping[str, Any], images: Mapping[str, str]) -> list[str]:
    e = html.escape
    parts = ["<h2>Requirements: margins and worst scenarios</h2>"]
    for row in summary["requirements"]:
        parts.append(f"<h3 id='{e(safe_name(row['id']))}'>{e(row['id'])}: {e(row['title'])}</h3>")
        if row["id"] in images:
            parts.append(f"<img src='{e(images[row['id']])}' alt='margin histogram of {e(row['id'])}'>")
        parts.append("<table><tr><th>index</th><th>margin</th><th>reason</th><th>replay</th></tr>")
        for w in row["worst"]:
            margin = "n/a" if w["margin"] is None else f"{w['margin']:+.6g} {row['unit']}"
            parts.append(
                f"<tr><td class='num'>{w['index']}</td><td class='num'>{e(margin)}</td><td>{e(w['reason'])}</td>"
                f"<td><code>{e(w['replay'])}</code></td></tr>"
            )
        parts.append("</table>")
    return parts


def _errors(summary: Mapping[str, Any]) -> list[str]:
    e = html.escape
    parts = [f"<h2>Errored scenarios ({summary['errored']})</h2>"]
    if summary["errors"]:
        kinds = ", ".join(f"{k}: {n}" for k, n in summary["error_kinds"].items())
        parts.append(f"<p>{e(kinds)}</p><table><tr><th>index</th><th>error</th><th>replay</th></tr>")
        for err in summary["errors"][:200]:
            parts.append(
                f"<tr><td class='num'>{err['index']}</td><td>{e(err['error'])}</td>"
                f"<td><code>{e(err['replay'])}</code></td></tr>"
            )
        parts.append("</table>")
    return parts
