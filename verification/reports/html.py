"""``report.html``: one self-contained page (inline CSS, plots linked relatively), read top-down.

Sections: summary, traceability matrix, failures (where and why, with the plot), requirements, scenarios
(metrics, events, verdicts, plot), provenance and timings.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.verification.monitors.results import RunResults, ScenarioResult
from slopeland.verification.monitors.verdict import Verdict
from slopeland.verification.reports.model import (
    ERR,
    FAIL,
    NA,
    PASS,
    UNVERIFIABLE,
    ReportView,
    RequirementInfo,
    Summary,
    build_view,
    exit_meaning,
    mentioned_signal,
    not_exercised,
    safe_name,
    summarize,
    where_text,
)

_CSS = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 1.5em auto; max-width: 1400px; color: #222; }
h1, h2, h3 { margin: 1.2em 0 0.4em; } h1 { margin-top: 0; }
table { border-collapse: collapse; margin: 0.4em 0 1em; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: left; vertical-align: top; }
th { background: #f2f2f2; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
td.PASS { background: #e3f6e3; } td.FAIL { background: #fbe0e0; font-weight: 600; }
td.ERR { background: #fff1c9; } td.UNV { background: #f0dcf5; } td.na { color: #999; }
td.cell { white-space: nowrap; font-family: monospace; }
.exit0 { color: #17671a; } .exit1 { color: #a61b1b; }
.partial { background: #fff1c9; padding: 4px; }
.baseline { color: #666; font-style: italic; }
img { max-width: 100%; border: 1px solid #ddd; }
code, pre { background: #f6f6f6; padding: 0 3px; }
"""
_STATUS_CLASS = {PASS: "PASS", FAIL: "FAIL", UNVERIFIABLE: "UNV", ERR: "ERR", NA: "na"}


def write_html(
    path: str | Path,
    results: RunResults,
    requirements_meta: Sequence[Any],
    plot_paths: Mapping[str, str | Path],
) -> Path:
    """Write the HTML report; ``plot_paths`` maps scenario ids to their PNGs (linked relative to ``path``)."""
    path = Path(path)
    view = build_view(results, requirements_meta)
    images = {sid: Path(os.path.relpath(p, path.parent)).as_posix() for sid, p in plot_paths.items()}
    partial = (
        [f"<p class='partial'><strong>PARTIAL</strong>: {escape(results.partial)}.</p>"] if results.partial else []
    )
    body = [
        "<h1>slopeland verify</h1>",
        *partial,
        *_summary(summarize(results, view), view),
        *_matrix(view),
        *_failures(view, images),
        *_requirements(view),
        *_scenarios(view, images),
        "<h2 id='provenance'>Provenance</h2>",
        _kv_table(results.provenance),
        "<h2 id='timings'>Timings [s]</h2>",
        _kv_table(results.timings_s),
    ]
    page = [
        "<!DOCTYPE html>",
        "<html lang='en'><head><meta charset='utf-8'><title>slopeland verify report</title>",
        f"<style>{_CSS}</style></head><body>",
        *body,
        "</body></html>",
    ]
    path.write_text("\n".join(page) + "\n", encoding="utf-8")
    return path


def _summary(summary: Summary, view: ReportView) -> list[str]:
    counts = ", ".join(f"{n} {status}" for status, n in summary.counts.items())
    lines = [
        f"<p class='exit{summary.exit_code}'><strong>Exit {summary.exit_code}</strong>: "
        f"{escape(exit_meaning(summary.exit_code))}.</p>",
        f"<p>{summary.scenarios} scenarios ({summary.baseline_scenarios} baseline, "
        f"{len(summary.errored_scenarios)} errored) &times; {len(view.requirements)} requirements: "
        f"{escape(counts)}.</p>",
    ]
    gating = [
        f"<li><a href='#{_fail_anchor(v.requirement_id, v.scenario_id)}'>{escape(v.requirement_id)}</a> "
        f"on {escape(v.scenario_id)}</li>"
        for v in summary.gating_failures
    ]
    gating += [
        f"<li><a href='#scn-{safe_name(sid)}'>{escape(sid)}</a>: run errored</li>"
        for sid in summary.errored_gating_scenarios
    ]
    if gating:
        lines += ["<p>Gating failures (must, non-baseline):</p><ul>", *gating, "</ul>"]
    for kind, ids in not_exercised(view).items():
        if ids:
            lines.append(f"<p class='exit1'>Not exercised ({kind}): {escape(', '.join(ids))}</p>")
    return lines


def _matrix(view: ReportView) -> list[str]:
    heads = "".join(f"<th title='{escape(s.scenario_id)}'>{_scenario_link(view, s)}</th>" for s in view.scenarios)
    rows = [
        "<h2 id='matrix'>Traceability matrix</h2>",
        "<table><tr><th>ID</th><th>title</th><th>severity</th><th>applies to</th>" + heads + "</tr>",
    ]
    for r in view.requirements:
        cells = "".join(_matrix_cell(view, r, s) for s in view.scenarios)
        rows.append(
            f"<tr><td><a href='#req-{safe_name(r.id)}'>{escape(r.id)}</a></td><td>{escape(r.title)}</td>"
            f"<td>{escape(r.severity)}</td><td>{escape(', '.join(r.applies_to))}</td>{cells}</tr>"
        )
    rows.append("</table>")
    rows += ["<p>Scenario keys (<span class='baseline'>baseline</span>: reported, not gating):</p><ul>"]
    rows += [
        f"<li>{_scenario_link(view, s)}: {escape(s.scenario_id)} [{escape(', '.join(s.tags))}]</li>"
        for s in view.scenarios
    ]
    rows.append("</ul>")
    return rows


def _scenario_link(view: ReportView, s: ScenarioResult) -> str:
    css = " class='baseline'" if s.baseline else ""
    return f"<a href='#scn-{safe_name(s.scenario_id)}'{css}>{view.keys[s.scenario_id]}</a>"


def _matrix_cell(view: ReportView, r: RequirementInfo, s: ScenarioResult) -> str:
    cell = view.cell(r.id, s.scenario_id)
    text = escape(cell.text)
    if cell.status == FAIL:
        text = f"<a href='#{_fail_anchor(r.id, s.scenario_id)}'>{text}</a>"
    return f"<td class='cell {_STATUS_CLASS[cell.status]}'>{text}</td>"


def _fail_anchor(requirement_id: str, scenario_id: str) -> str:
    return f"fail-{safe_name(requirement_id)}--{safe_name(scenario_id)}"


def _failures(view: ReportView, images: Mapping[str, str]) -> list[str]:
    failed = view.failed()
    lines = [f"<h2 id='failures'>Failures ({len(failed)})</h2>"]
    if not failed:
        lines.append("<p>No requirement failed.</p>")
    for r, s, v in failed:
        role = "baseline, not gating" if s.baseline else f"{escape(v.severity)}"
        lines += [
            f"<h3 id='{_fail_anchor(r.id, s.scenario_id)}'>{escape(r.id)} on {escape(s.scenario_id)} "
            f"<small>({role})</small></h3>",
            f"<p>{escape(r.title)}</p>",
            f"<p><strong>Where:</strong> {escape(_where(v, r, s))}</p>",
            f"<p><strong>Why:</strong> {escape(v.reason)}</p>",
            *_image(images, s.scenario_id),
        ]
    return lines


def _where(v: Verdict, r: RequirementInfo, s: ScenarioResult) -> str:
    """Margin, time of the worst value and, when the check names a trace signal, its value there."""
    where = where_text(v)
    if v.t_worst_s is not None and s.trace is not None and len(s.trace) > 0:
        signal = mentioned_signal(f"{r.check} {v.reason}", s.trace.columns)
        if signal is not None and signal != "t":
            value = float(np.interp(v.t_worst_s, s.trace.t, s.trace.columns[signal]))
            where += f", where {signal} = {value:.6g}"
    return where


def _image(images: Mapping[str, str], scenario_id: str) -> list[str]:
    if scenario_id not in images:
        return []
    return [f"<p><img src='{escape(images[scenario_id])}' alt='plot of {escape(scenario_id)}' loading='lazy'></p>"]


def _requirements(view: ReportView) -> list[str]:
    lines = ["<h2 id='requirements'>Requirements</h2>"]
    for r in view.requirements:
        fields = {
            "severity": r.severity,
            "applies to": ", ".join(r.applies_to),
            "unit": r.unit,
            "check": r.check,
            "rationale": r.rationale,
        }
        lines += [
            f"<h3 id='req-{safe_name(r.id)}'>{escape(r.id)}: {escape(r.title)}</h3>",
            f"<p>{escape(r.text)}</p>",
            _kv_table(fields),
        ]
    return lines


def _scenarios(view: ReportView, images: Mapping[str, str]) -> list[str]:
    lines = ["<h2 id='scenarios'>Scenarios</h2>"]
    for s in view.scenarios:
        role = " <small class='baseline'>(baseline: not gating)</small>" if s.baseline else ""
        lines += [
            f"<h3 id='scn-{safe_name(s.scenario_id)}'>{view.keys[s.scenario_id]}: {escape(s.scenario_id)}{role}</h3>",
            f"<p>Tags: {escape(', '.join(s.tags)) or '&ndash;'}</p>",
        ]
        if s.error is not None:
            lines.append(f"<p class='exit1'><strong>Run errored:</strong> {escape(s.error)}</p>")
        lines += ["<h4>Settings</h4>", _kv_table(s.scenario)]
        if s.trace is not None:
            lines += ["<h4>Metrics</h4>", _kv_table(s.trace.metrics)]
            lines += ["<h4>Events [s]</h4>", _kv_table(s.trace.events)]
        lines += ["<h4>Verdicts</h4>", _verdict_table(s.verdicts), *_image(images, s.scenario_id)]
    return lines


def _verdict_table(verdicts: Iterable[Verdict]) -> str:
    rows = [
        f"<tr><td>{escape(v.requirement_id)}</td><td class='cell {PASS if v.passed else FAIL}'>"
        f"{PASS if v.passed else FAIL}</td><td class='num'>{_value(v.margin)}</td><td>{escape(v.unit)}</td>"
        f"<td class='num'>{_value(v.t_worst_s)}</td><td>{escape(v.reason)}</td></tr>"
        for v in verdicts
    ]
    if not rows:
        return "<p>No verdicts.</p>"
    names = ("requirement", "result", "margin", "unit", "t_worst [s]", "reason")
    head = "<tr>" + "".join(f"<th>{name}</th>" for name in names) + "</tr>"
    return "<table>" + head + "".join(rows) + "</table>"


def _kv_table(data: Mapping[str, Any]) -> str:
    rows = "".join(f"<tr><th>{escape(str(k))}</th><td>{_value(v)}</td></tr>" for k, v in data.items())
    return f"<table>{rows}</table>" if rows else "<p>&ndash;</p>"


def _value(value: Any) -> str:
    if isinstance(value, Mapping):
        return _kv_table(value)
    if isinstance(value, float):
        return f"{value:.6g}"
    return escape("" if value is None else str(value))
