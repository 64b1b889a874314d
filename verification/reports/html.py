"""``report.html``: one self-contained page (inline CSS, script and images), read top-down.

Open on load: the exit status, the gating failures grouped by requirement (worst margin and its reason first),
the filters and the traceability matrix with the scenario legend. Collapsed: one section per failed
requirement (its text and check, the overlay plot of every failing scenario, where and why each failed), one
per scenario (links to its recording and trace, the command that replays it, its plot, verdicts, metrics,
events, settings), the requirement texts, provenance and timings. The matrix fits a 1400 px window for the
default scenario set (compact cells, sticky header and first column, horizontal scroll inside the table for
larger sets); every FAIL, ERR and n/a cell carries its reason on hover.
"""

from __future__ import annotations

import shlex
from collections.abc import Iterable, Mapping, Sequence
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from ..cosim.conformance import CONTACT_CASES
from ..monitors.ranking import worst_first_key
from ..monitors.results import RunResults, ScenarioResult
from ..monitors.verdict import Verdict
from ..outdir import write_text
from .compare import Comparison, comparison_meaning
from .model import (
    STATUSES,
    VERIFIED,
    Cell,
    ReportView,
    RequirementInfo,
    Summary,
    build_view,
    compact_margin,
    exit_meaning,
    format_margin,
    gates,
    mentioned_signal,
    not_exercised,
    rollup,
    rollup_counts,
    safe_name,
    summarize,
    where_text,
)
from .page import details, filter_bar, image, kv_table, page, value_html
from .results_json import artefacts

__all__ = ["cell_html", "write_html"]


def write_html(path: str | Path, results: RunResults, requirements_meta: Sequence[Any],
               plot_paths: Mapping[str, str | Path], *, requirement_plots: Mapping[str, str | Path] | None = None,
               title: str = "slopeland verify", view: ReportView | None = None,
               foreign: Sequence[str] = (), comparison: Comparison | None = None) -> Path:  # fmt: skip
    """Write the report; ``plot_paths`` (scenario id) and ``requirement_plots`` (requirement id) are inlined.

    ``view``: the :class:`ReportView` of ``results`` and ``requirements_meta`` when already built; ``foreign``:
    files in the folder slopeland did not write (listed, they were left in place); ``comparison``: the run's
    comparison with ``verify --against``'s BASE (a banner linking compare.html, changed cells marked).
    """
    path = Path(path)
    view = build_view(results, requirements_meta) if view is None else view
    summary = summarize(results, view)
    tags = sorted({t for s in view.scenarios for t in s.tags})
    body = [
        f"<h1>{escape(title)}</h1>",
        *_banner(summary, view, results),
        *_foreign(foreign),
        *_compared(comparison),
        filter_bar(tags),
        *_gating_summary(view),
        *_matrix(view, changed_pairs(comparison)),
        *_legend(view, path.parent),
        *_failed_requirements(view, requirement_plots or {}, path.parent),
        *_scenarios(view, plot_paths, results.replay, path.parent),
        *_requirements(view),
        *details(
            "<h2 id='provenance'>Provenance and timings</h2>",
            [kv_table(results.provenance), "<h3>Timings [s]</h3>", kv_table(results.timings_s)],
        ),
    ]
    return write_text(path, page(f"{title} report", body))


def _banner(summary: Summary, view: ReportView, results: RunResults) -> list[str]:
    counts = " ".join(
        f"<span class='badge {STATUSES[s].css}' title='{escape(STATUSES[s].meaning)}'>{n} {escape(s)}</span>"
        for s, n in summary.counts.items()
    )
    prov = results.provenance
    where = " &middot; ".join(escape(str(prov[k])) for k in ("git_commit", "timestamp_utc") if prov.get(k))
    idle = [f"<p class='banner exit1'>Not exercised ({kind}): {escape(', '.join(ids))}</p>"
            for kind, ids in not_exercised(view).items() if ids]  # fmt: skip
    partial = f"<p class='banner exit1'><strong>PARTIAL</strong>: {escape(results.partial or '')}.</p>"
    return [
        *([partial] if results.partial else []),
        *_plant_banner(results),
        f"<div class='banner exit{summary.exit_code}'><strong>Exit {summary.exit_code}</strong>: "
        f"{escape(exit_meaning(summary.exit_code))} &mdash; {summary.gating_count} gating failure(s).</div>",
        _rollup_line(view),
        *idle,
        f"<p>{summary.scenarios} scenarios ({summary.baseline_scenarios} baseline: reported, not gating; "
        f"{len(summary.errored_scenarios)} errored) &times; {len(view.requirements)} requirements: {counts}"
        + (f" <span class='muted'>({where})</span>" if where else "")
        + "</p>",
    ]


def _rollup_line(view: ReportView) -> str:
    """``6 of 22 verified, 16 failed, ...`` on the non-baseline scenarios (the IDs behind each count on hover),
    and the baseline scenarios' apart."""
    statuses = rollup(view)
    parts = []
    for name, n in rollup_counts(statuses).items():
        ids = ", ".join(rid for rid, st in statuses.items() if st["status"] == name) or "none"
        count = f"{n} of {len(statuses)}" if name == VERIFIED else str(n)
        parts.append(f"<span class='rollup' data-rollup='{escape(name)}' title='{escape(ids)}'>{count} "
                     f"{escape(name)}</span>")  # fmt: skip
    baseline = ", ".join(f"{n} {name}" for name, n in rollup_counts(statuses, "baseline_status").items())
    return (f"<p id='rollup'><strong>Requirements</strong> on the non-baseline scenarios: {', '.join(parts)} "
            f"<span class='muted'>(on the baseline scenarios, apart: {escape(baseline)})</span></p>")  # fmt: skip


def _compared(c: Comparison | None) -> list[str]:
    """The comparison with ``--against``'s BASE: its counts, exit reason and files."""
    if c is None:
        return []
    counts = (f"{len(c.new_failures)} new failure(s), {len(c.fixed_failures)} fixed, {len(c.margin_changes)} "
              f"margin change(s) beyond {100 * c.tolerance:g} % of the threshold")  # fmt: skip
    if c.units_changed:
        counts += f"; margins not compared where their units differ ({', '.join(c.units_changed)})"
    return [f"<div class='banner exit{c.exit_code}'><strong>Compared with</strong> <code>{escape(c.base)}</code>: "
            f"{counts} (changed cells marked &#x394; in the matrix); exit {c.exit_code}: "
            f"{escape(comparison_meaning(c))} &mdash; <a href='compare.html'>compare.html</a>, "
            "<a href='compare.json'>compare.json</a></div>"]  # fmt: skip


def changed_pairs(c: Comparison | None) -> dict[tuple[str, str], str]:
    """(requirement id, scenario id) -> how it changed against BASE, for every pair the comparison lists."""
    if c is None:
        return {}
    out = {}
    for kind, changes in (("new failure", c.new_failures), ("fixed", c.fixed_failures),
                          ("margin changed", c.margin_changes)):  # fmt: skip
        for x in changes:
            before = "absent" if x.base_status is None else f"{x.base_status} {_margin_text(x.base_margin)}"
            out[x.requirement_id, x.scenario_id] = f"{kind} against BASE: {before} -> {x.new_status} " \
                                                   f"{_margin_text(x.new_margin)}"  # fmt: skip
    return out


def _margin_text(margin: float | None) -> str:
    return "n/e" if margin is None else format_margin(margin)


def _plant_banner(results: RunResults) -> list[str]:
    """The plant's warnings (units, conformance, skipped rows) and its contact case, above everything else."""
    lines = []
    if results.plant_warnings:
        items = "".join(f"<li>{escape(w)}</li>" for w in results.plant_warnings)
        lines.append(f"<div class='banner exit1'><strong>Plant warnings</strong><ul>{items}</ul></div>")
    case = results.conformance.get("contact_case")
    if case:
        lines.append(f"<p class='muted'>Plant contact: {escape(CONTACT_CASES.get(case, case))}.</p>")
    return lines


def _flown_table(flown: Mapping[str, Mapping[str, Any]]) -> str:
    """Each contract parameter's value as flown and its source."""
    rows = "".join(f"<tr><td>{escape(n)}</td><td class='num'>{value_html(e.get('value'))}</td>"
                   f"<td>{escape(str(e.get('source')))}</td></tr>" for n, e in flown.items())  # fmt: skip
    return f"<table><tr><th>parameter</th><th>value as flown</th><th>source</th></tr>{rows}</table>"


def _foreign(names: Sequence[str], shown: int = 50) -> list[str]:
    if not names:
        return []
    more = f" and {len(names) - shown} more (outputs.json lists them all)" if len(names) > shown else ""
    listed = ", ".join(f"<code>{escape(n)}</code>" for n in names[:shown])
    return [f"<p class='muted'>Foreign files (in this folder, not written by slopeland, left in place): {listed}"
            f"{more}</p>"]  # fmt: skip


def _scenario_link(view: ReportView, s: ScenarioResult) -> str:
    css = " class='baseline'" if s.baseline else ""
    key = view.marked_key(s)
    return f"<a href='#scn-{safe_name(s.scenario_id)}'{css} title='{escape(s.scenario_id)}'>{key}</a>"


def _worst_first(cells: Sequence[tuple[ScenarioResult, Cell]]) -> list[tuple[ScenarioResult, Cell]]:
    """The failing cells worst first (:func:`~slopeland.verification.monitors.ranking.worst_first_key`)."""

    def key(item: tuple[int, tuple[ScenarioResult, Cell]]) -> tuple:
        i, (s, cell) = item
        end = s.trace.events.get("end") if s.trace is not None else None
        return worst_first_key(None if cell.verdict is None else cell.verdict.margin, end, i)

    return [cell for _, cell in sorted(enumerate(cells), key=key)]


def _failing(view: ReportView, r: RequirementInfo, gating: bool | None) -> list[tuple[ScenarioResult, Cell]]:
    """The failing cells of ``r`` (only gating or non-gating ones when ``gating`` says so)."""
    found = []
    for s in view.scenarios:
        cell = view.cell(r.id, s.scenario_id)
        if cell.failing and (gating is None or gates(r, s) == gating):
            found.append((s, cell))
    return found


def _summary_rows(view: ReportView, gating: bool) -> list[str]:
    rows = []
    for r in view.requirements:
        failing = _failing(view, r, gating)
        if not failing:
            continue
        ranked = _worst_first(failing)
        worst_s, worst = ranked[0]
        margin = _margin_summary([c for _, c in failing], r.unit)
        rank = {s.scenario_id: i for i, (s, _) in enumerate(ranked)}
        keys = " ".join(_failing_key(view, s, c, rank[s.scenario_id]) for s, c in failing)
        statuses = " ".join(sorted({c.status for _, c in failing}))
        tags = " ".join(sorted({t for s, _ in failing for t in s.tags}))
        rows.append(
            f"<tr class='filterable' data-req='{escape(r.id)}' data-sev='{escape(r.severity)}' "
            f"data-statuses='{statuses}' data-tags='{escape(tags)}' data-gating='{int(gating)}'>"
            f"<td><a href='#req-fail-{safe_name(r.id)}'>{escape(r.id)}</a></td><td>{escape(r.severity)}</td>"
            f"<td>{escape(r.title)}</td><td><span class='n'>{len(failing)}</span>: {keys}</td>"
            f"<td class='num worst-margin' data-unit='{escape(r.unit)}'>{escape(margin)}</td>"
            f"<td class='worst-why'>{_scenario_link(view, worst_s)}: {escape(worst.reason)}</td></tr>"
        )
    return rows


def _failing_key(view: ReportView, s: ScenarioResult, cell: Cell, rank: int) -> str:
    """One failing scenario of a summary row, with what the filters need to redo the row over the scenarios
    they leave (its tags, its cell's status, margin, rank among the row's worst-first order, its "why")."""
    margin = "" if cell.verdict is None or cell.verdict.margin is None else repr(cell.verdict.margin)
    why = f"{_scenario_link(view, s)}: {escape(cell.reason)}"
    return (
        f"<span class='fs' data-tags='{escape(' '.join(s.tags))}' data-status='{escape(cell.status)}' "
        f"data-margin='{margin}' data-rank='{rank}' data-why='{escape(why)}'>{_scenario_link(view, s)}</span>"
    )


def _margin_summary(cells: Sequence[Cell], unit: str) -> str:
    """The smallest margin and how many failures have none: ``-1.7 m/s; 3 not evaluable``."""
    margins = [c.verdict.margin for c in cells if c.verdict is not None and c.verdict.margin is not None]
    missing = len(cells) - len(margins)
    parts = ([f"{min(margins):+.4g} {unit}".rstrip()] if margins else []) + (
        [f"{missing} not evaluable"] if missing else [])  # fmt: skip
    return "; ".join(parts)


_SUMMARY_HEAD = ("<table><tr><th>requirement</th><th>sev</th><th>title</th><th>failing scenarios</th>"
                 "<th>worst margin</th><th>worst case: why</th></tr>")  # fmt: skip


def _gating_summary(view: ReportView) -> list[str]:
    rows = _summary_rows(view, gating=True)
    lines = [
        f"<h2 id='summary'>Gating failures by requirement (<span class='count' data-of='#gating-table'>"
        f"{len(rows)}</span>)</h2>"
    ]
    lines += [_SUMMARY_HEAD.replace("<table>", "<table id='gating-table'>"), *rows, "</table>"] if rows \
        else ["<p>No gating failure.</p>"]  # fmt: skip
    other = _summary_rows(view, gating=False)
    if other:
        head = _SUMMARY_HEAD.replace("<table>", "<table id='nongating-table'>")
        lines += details(f"Non-gating failures (<span class='count' data-of='#nongating-table'>{len(other)}</span> "
                         "requirements: should, or baseline scenarios)", [head, *other, "</table>"])  # fmt: skip
    return lines


def cell_html(view: ReportView, r: RequirementInfo, s: ScenarioResult, col: int, changed: str | None = None) -> str:
    """One matrix cell: compact text, status class, data for the filters, the reason on hover; ``changed``: how
    it changed against a compared BASE (marked with a delta, said on hover)."""
    cell = view.cell(r.id, s.scenario_id)
    status = STATUSES[cell.status]
    margin = None if cell.verdict is None else cell.verdict.margin
    value = "n/e" if margin is None else compact_margin(margin)
    text = status.short if cell.verdict is None else status.short + value
    gating = gates(r, s) and cell.failing
    css = f"cell {status.css}" + ((" gating" if gating else " nongating") if cell.failing else "")
    hover = f"{cell.status} {r.id} on {s.scenario_id}" + (f": {cell.reason}" if cell.reason else "")
    if changed:
        css, text, hover = css + " changed", "\u0394" + text, f"{hover} ({changed})"
    inner = escape(text)
    if cell.failing and cell.verdict is not None:
        inner = f"<a href='#{fail_anchor(r.id, s.scenario_id)}'>{inner}</a>"
    return (f"<td class='{css}' data-col='{col}' data-status='{escape(cell.status)}' data-gating='{int(gating)}' "
            f"title='{escape(hover)}'>{inner}</td>")  # fmt: skip


def fail_anchor(requirement_id: str, scenario_id: str) -> str:
    return f"fail-{safe_name(requirement_id)}--{safe_name(scenario_id)}"


def _matrix(view: ReportView, changed: Mapping[tuple[str, str], str]) -> list[str]:
    heads = "".join(
        f"<th data-col='{i}' data-tags='{escape(' '.join(s.tags))}'>{_scenario_link(view, s)}</th>"
        for i, s in enumerate(view.scenarios)
    )
    rows = [
        "<h2 id='matrix'>Traceability matrix</h2>",
        "<p class='muted'>Cells: &#x2713; holds, &#x2717; fails (margin in the requirement's unit; n/e = not "
        "evaluable); solid outline = gating, hatched = not gating (should, or baseline scenario *). Hover a cell for "
        "its reason; click a failure for where and why.</p>",
        "<div class='matrix-wrap'><table class='matrix'>",
        f"<thead><tr><th class='rid'>requirement</th><th>sev</th><th>unit</th>{heads}</tr></thead><tbody>",
    ]
    for r in view.requirements:
        cells = "".join(
            cell_html(view, r, s, i, changed.get((r.id, s.scenario_id))) for i, s in enumerate(view.scenarios)
        )
        rows.append(
            f"<tr data-sev='{escape(r.severity)}' data-req='{escape(r.id)}'><th class='rid'>"
            f"<a href='#req-{safe_name(r.id)}' title='{escape(r.title)}'>{escape(r.id)}</a></th>"
            f"<td>{escape(r.severity)}</td><td>{escape(r.unit)}</td>{cells}</tr>"
        )
    rows.append("</tbody></table></div>")
    return rows


def _links(out: Path, scenario_id: str) -> str:
    found = artefacts(out, scenario_id)
    links = [f"<a href='{escape(rel)}'>{name}</a>" for name, rel in found.items() if rel]
    return " ".join(links) or "<span class='muted'>&ndash;</span>"


def scenario_filter_attrs(column: int) -> str:
    """A scenario's row or section as the filters see it: its matrix ``column``, so every filter (severity,
    requirement, tag, verdicts, gating only) shows it exactly when it shows that column."""
    return f"data-scn='{column}'"


def _legend(view: ReportView, out: Path) -> list[str]:
    rows = [
        f"<tr {scenario_filter_attrs(i)}><td>{_scenario_link(view, s)}</td>"
        f"<td>{escape(s.scenario_id)}</td><td>{escape(', '.join(s.tags))}</td>"
        f"<td>{escape(_end(s))}</td><td>{_links(out, s.scenario_id)}</td></tr>"
        for i, s in enumerate(view.scenarios)
    ]
    head = "<table id='scenario-keys'><tr><th>key</th><th>scenario</th><th>tags</th><th>end</th><th>files</th></tr>"
    return details("Scenario keys (* = baseline: reported, not gating)", [head, *rows, "</table>"], open_=True)


def _end(s: ScenarioResult) -> str:
    if s.error is not None:
        return f"errored: {s.error}"
    return str(s.trace.metrics.get("end_reason")) if s.trace is not None else ""


def _where(v: Verdict, r: RequirementInfo, s: ScenarioResult) -> str:
    """Margin, time of the worst value and, when the check names a trace signal, its value there."""
    where = where_text(v)
    if v.t_worst_s is not None and s.trace is not None and len(s.trace) > 0:
        signal = mentioned_signal(f"{r.check} {v.reason}", s.trace.columns)
        if signal is not None and signal != "t":
            value = float(np.interp(v.t_worst_s, s.trace.t, s.trace.columns[signal]))
            where += f", where {signal} = {value:.6g}"
    return where


def _failed_requirements(view: ReportView, plots: Mapping[str, str | Path], out: Path) -> list[str]:
    failed = [(r, failing) for r in view.requirements if (failing := _failing(view, r, None))]
    lines = [f"<h2 id='failed-requirements'>Failed requirements ({len(failed)})</h2>",
             _toggles("#failed-requirements-list")]  # fmt: skip
    body = []
    for r, failing in failed:
        gating = any(gates(r, s) for s, _ in failing)
        summary = (f"<span id='req-fail-{safe_name(r.id)}'>{escape(r.id)}</span> ({escape(r.severity)}) "
                   f"{escape(r.title)} &mdash; fails on {len(failing)}" + (" (gating)" if gating else ""))  # fmt: skip
        rows = [_failure_row(view, r, s, cell, out) for s, cell in failing]
        content = [f"<p>{escape(r.text)}</p><p>Check: <code>{escape(r.check)}</code></p>"]
        if r.id in plots:
            content.append(f"<p>{image(plots[r.id], f'failing scenarios of {r.id}')}</p>")
        content += [
            "<table><tr><th>scenario</th><th>margin, where</th><th>why</th>"
            "<th>recording at the worst instant (from this folder)</th></tr>",
            *rows,
            "</table>",
        ]
        tags = " ".join(sorted({t for s, _ in failing for t in s.tags}))
        attrs = (f"class='filterable' data-req='{escape(r.id)}' data-sev='{escape(r.severity)}' "
                 f"data-tags='{escape(tags)}' data-gating='{int(gating)}'")  # fmt: skip
        body += details(summary, content, attrs=attrs)
    return [*lines, "<div id='failed-requirements-list'>", *body, "</div>"]


def _at_instant(out: Path, s: ScenarioResult, v: Verdict | None) -> str:
    """The scenario's recording and the command opening it at the verdict's worst instant (``view --at``)."""
    rel = artefacts(out, s.scenario_id)["recording"]
    if rel is None:
        return "<span class='muted'>no recording</span>"
    link = f"<a href='{escape(rel)}'>recording</a>"
    if v is None or v.t_worst_s is None:
        return link
    at = f"<span class='nw'>--at {v.t_worst_s:g}</span>"  # (breaks at spaces only, never inside the time)
    return f"{link} <code class='cmd'>{escape(shlex.join(['slopeland', 'view', rel]))} {at}</code>"


def _failure_row(view: ReportView, r: RequirementInfo, s: ScenarioResult, cell: Cell, out: Path) -> str:
    where = cell.reason if cell.verdict is None else _where(cell.verdict, r, s)
    why = "" if cell.verdict is None else cell.verdict.reason
    role = " (baseline)" if s.baseline else ""
    return (f"<tr id='{fail_anchor(r.id, s.scenario_id)}'><td>{_scenario_link(view, s)} "
            f"{escape(s.scenario_id)}{role}</td><td>{escape(where)}</td><td>{escape(why)}</td>"
            f"<td>{_at_instant(out, s, cell.verdict)}</td></tr>")  # fmt: skip


def _toggles(target: str) -> str:
    return (f"<p><button type='button' data-toggle='open' data-target='{target}'>expand all</button> "
            f"<button type='button' data-toggle='close' data-target='{target}'>collapse all</button></p>")  # fmt: skip


def _scenarios(view: ReportView, plots: Mapping[str, str | Path], replay: Mapping[str, str],
               out: Path) -> list[str]:  # fmt: skip
    lines = ["<h2 id='scenarios'>Scenarios</h2>", _toggles("#scenario-list"), "<div id='scenario-list'>"]
    for column, s in enumerate(view.scenarios):
        statuses = [view.cell(r.id, s.scenario_id).status for r in view.requirements]
        fails = sum(STATUSES[st].failing for st in statuses)
        summary = (f"<span id='scn-{safe_name(s.scenario_id)}'>{view.marked_key(s)}</span> "
                   f"{escape(s.scenario_id)} <span class='muted'>[{escape(', '.join(s.tags))}] end: {escape(_end(s))}"
                   f"</span> &mdash; {fails} failing")  # fmt: skip
        content = [f"<p>Files: {_links(out, s.scenario_id)}</p>"]
        if s.scenario_id in replay:
            content.append(f"<p>Replay: <code>{escape(replay[s.scenario_id])}</code></p>")
        if s.error is not None:
            content.append(f"<p class='banner exit1'><strong>Run errored:</strong> {escape(s.error)}</p>")
        if s.scenario_id in plots:
            content.append(f"<p>{image(plots[s.scenario_id], f'plot of {s.scenario_id}')}</p>")
        content += ["<h4>Verdicts</h4>", _verdict_table(s.verdicts)]
        if s.trace is not None:
            content += details("Metrics and events", [kv_table(s.trace.metrics), kv_table(s.trace.events)])
        flown = s.scenario.get("plant_parameters_flown")
        if flown:
            content += details("Plant parameters as flown", [_flown_table(flown)])
        content += details("Settings", [kv_table({k: v for k, v in s.scenario.items()
                                                   if k != "plant_parameters_flown"})])  # fmt: skip
        lines += details(summary, content, attrs=scenario_filter_attrs(column))
    return [*lines, "</div>"]


def _verdict_table(verdicts: Iterable[Verdict]) -> str:
    rows = [
        f"<tr><td>{escape(v.requirement_id)}</td><td class='cell {STATUSES['PASS' if v.passed else 'FAIL'].css}'>"
        f"{'PASS' if v.passed else 'FAIL'}</td><td class='num'>{value_html(v.margin)}</td><td>{escape(v.unit)}</td>"
        f"<td class='num'>{value_html(v.t_worst_s)}</td><td>{escape(v.reason)}</td></tr>"
        for v in verdicts
    ]
    if not rows:
        return "<p>No verdicts.</p>"
    names = ("requirement", "result", "margin", "unit", "t_worst [s]", "reason")
    return "<table><tr>" + "".join(f"<th>{n}</th>" for n in names) + "</tr>" + "".join(rows) + "</table>"


def _requirements(view: ReportView) -> list[str]:
    rows = [
        f"<tr id='req-{safe_name(r.id)}' class='filterable' data-req='{escape(r.id)}' data-sev='{escape(r.severity)}'>"
        f"<td>{escape(r.id)}</td><td>{escape(r.severity)}</td><td><strong>{escape(r.title)}</strong><br>"
        f"{escape(r.text)}</td><td><code>{escape(r.check)}</code><br>unit: {escape(r.unit)}; applies to: "
        f"{escape(r.scope)}</td><td>{escape(r.rationale)}</td></tr>"
        for r in view.requirements
    ]
    head = "<table><tr><th>ID</th><th>sev</th><th>requirement</th><th>check</th><th>rationale</th></tr>"
    return details(f"<h2 id='requirements'>Requirements ({len(rows)})</h2>", [head, *rows, "</table>"])
