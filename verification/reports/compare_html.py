"""``compare.json`` and ``compare.html``: a comparison of two runs (:mod:`.compare`) as data and as a page."""

from __future__ import annotations

from html import escape
from pathlib import Path

from ..jsondata import dumps
from ..outdir import write_text
from .compare import Comparison, PairChange, comparison_meaning, rate_text
from .model import STATUSES, format_margin
from .page import image, page

__all__ = ["write_comparison"]


def write_comparison(out: str | Path, comparison: Comparison) -> tuple[Path, Path]:
    """Write ``out/compare.json`` and ``out/compare.html``; return both paths."""
    out = Path(out)
    json_path = write_text(out / "compare.json", dumps(comparison.to_dict(), indent=2) + "\n")
    body = [*_body(comparison), *_signals(comparison, out)]
    return json_path, write_text(out / "compare.html", page("slopeland compare", body))


def _signals(c: Comparison, out: Path) -> list[str]:
    """The changed pairs' key signals (largest difference, the band, the overlay) and the configuration
    differences behind them."""
    if c.kind != "verify" or not c.changed_pairs:
        return []
    tol = c.signal_tolerance
    outside = sum(not d.within for d in c.signals)
    body = [f"<h2 id='signals'>Signals of the changed pairs ({len(c.signals)}; {outside} outside the band)</h2>",
            f"<p>NEW against BASE on BASE's samples over the span both flew; within when |NEW - BASE| &lt;= atol + "
            f"rtol |BASE| (default atol {tol.get('atol', 0):g}, rtol {tol.get('rtol', 0):g}"
            + "".join(f", {escape(k)}: atol {v:g}" for k, v in tol.get("atol_by_signal", {}).items())
            + "".join(f", {escape(k)}: rtol {v:g}" for k, v in tol.get("rtol_by_signal", {}).items())
            + ").</p>"]  # fmt: skip
    if c.signals:
        body.append(
            "<table><tr><th>requirement</th><th>scenario</th><th>signal</th><th>largest |NEW - BASE|</th>"
            "<th>at t [s]</th><th>BASE / NEW there</th><th>band there</th><th>span [s]</th><th>result</th></tr>"
        )
        for d in c.signals:
            result = "within" if d.within else "<strong>outside</strong>"
            body.append(
                f"<tr><td>{escape(d.requirement_id)}</td><td>{escape(d.scenario_id)}</td><td>{escape(d.signal)}</td>"
                f"<td class='num'>{d.max_abs_diff:.4g} {escape(d.unit)}</td><td class='num'>{d.t_s:.4g}</td>"
                f"<td class='num'>{d.base_value:.4g} / {d.new_value:.4g}</td><td class='num'>{d.allowed:.3g}</td>"
                f"<td class='num'>0-{d.span_s[1]:.4g} (BASE {d.base_end_s:.4g}, NEW {d.new_end_s:.4g})</td>"
                f"<td>{result}</td></tr>"
            )
        body.append("</table>")
    for plot in dict.fromkeys(d.plot for d in c.signals if d.plot):
        body.append(f"<p>{image(out / plot, plot)}</p>")
    if c.signals_missing:
        body.append("<p>No signal comparison (a side kept no trace): " + ", ".join(
            f"{escape(m.requirement_id)} on {escape(m.scenario_id)} ({escape(m.missing)})" for m in c.signals_missing)
            + "</p>")  # fmt: skip
    body.append(f"<h2 id='configuration'>Configuration differences behind them ({len(c.configuration)})</h2>")
    if not c.configuration:
        return [*body, "<p>None: scenario settings, plant FMU and requirements are the same.</p>"]
    rows = "".join(f"<tr><td>{escape(x['what'])}</td><td>{escape(repr(x['base']))}</td><td>{escape(repr(x['new']))}"
                   "</td></tr>" for x in c.configuration)  # fmt: skip
    return [*body, f"<table><tr><th>what</th><th>BASE</th><th>NEW</th></tr>{rows}</table>"]


def _side(status: str | None, margin: float | None) -> str:
    if status is None:
        return "<span class='muted'>absent</span>"
    css = STATUSES[status].css if status in STATUSES else ""
    text = status if margin is None else f"{status} {format_margin(margin)}"
    return f"<span class='badge {css}'>{escape(text)}</span>"


def _rows(changes: list[PairChange]) -> list[str]:
    rows = ["<table><tr><th>requirement</th><th>scenario</th><th>BASE</th><th>NEW</th><th>delta</th><th>unit</th>"
            "<th>gating</th><th>NEW reason</th></tr>"]  # fmt: skip
    for c in changes:
        delta = "" if c.base_margin is None or c.new_margin is None else format_margin(c.new_margin - c.base_margin)
        rows.append(
            f"<tr><td>{escape(c.requirement_id)}</td><td>{escape(c.scenario_id)}</td>"
            f"<td>{_side(c.base_status, c.base_margin)}</td><td>{_side(c.new_status, c.new_margin)}</td>"
            f"<td class='num'>{escape(delta) or '&ndash;'}</td><td>{escape(c.unit)}</td>"
            f"<td>{'yes' if c.gating else 'no'}</td><td>{escape(c.reason)}</td></tr>"
        )
    return [*rows, "</table>"]


def _body(c: Comparison) -> list[str]:
    body = [
        "<h1>slopeland compare</h1>",
        f"<div class='banner exit{c.exit_code}'><strong>Exit {c.exit_code}</strong>: "
        f"{escape(comparison_meaning(c))}</div>",
        f"<p>BASE <code>{escape(c.base)}</code> &rarr; NEW <code>{escape(c.new)}</code> ({escape(c.kind)}; margin "
        f"tolerance {100 * c.tolerance:g} % of each threshold)</p>",
    ]
    for title, changes in (("New failures", c.new_failures), ("Fixed failures", c.fixed_failures),
                           ("Margin changes beyond tolerance", c.margin_changes)):  # fmt: skip
        body.append(f"<h2>{title} ({len(changes)})</h2>")
        body += _rows(changes) if changes else ["<p>None.</p>"]
    for title, names in (("Scenarios added", c.scenarios_added), ("Scenarios removed", c.scenarios_removed),
                         ("Requirements added", c.requirements_added),
                         ("Requirements removed", c.requirements_removed)):  # fmt: skip
        if names:
            body.append(f"<h2>{title} ({len(names)})</h2><p>{escape(', '.join(names))}</p>")
    if c.units_changed:
        units = ", ".join(
            f"{escape(rid)} {escape(a or '-')} &rarr; {escape(b or '-')}" for rid, (a, b) in c.units_changed.items()
        )
        body.append(f"<h2>Margins not compared: units differ ({len(c.units_changed)})</h2><p>{units}</p>")
    if c.rates:
        body.append("<h2>Pass rates (Wilson 95 %)</h2><table><tr><th>requirement</th><th>sev</th><th>BASE</th>"
                    "<th>NEW</th><th>change</th><th>intervals overlap</th></tr>")  # fmt: skip
        for r in c.rates:
            delta = "n/a" if r.delta_pp is None else f"{r.delta_pp:+.1f} pp"
            body.append(
                f"<tr><td>{escape(r.requirement_id)}</td><td>{escape(r.severity)}</td>"
                f"<td>{rate_text(r.base, r.base_interval)}</td><td>{rate_text(r.new, r.new_interval)}</td>"
                f"<td>{delta}</td><td>{'no: ' + r.direction if r.flagged else 'yes'}</td></tr>"
            )
        body.append("</table>")
    return body
