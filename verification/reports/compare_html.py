"""``compare.json`` and ``compare.html``: a comparison of two runs (:mod:`.compare`) as data and as a page."""

from __future__ import annotations

from html import escape
from pathlib import Path

from ..jsondata import dumps
from ..outdir import write_text
from .compare import Comparison, PairChange, comparison_meaning, rate_text
from .model import STATUSES, format_margin
from .page import page

__all__ = ["write_comparison"]


def write_comparison(out: str | Path, comparison: Comparison) -> tuple[Path, Path]:
    """Write ``out/compare.json`` and ``out/compare.html``; return both paths."""
    out = Path(out)
    json_path = write_text(out / "compare.json", dumps(comparison.to_dict(), indent=2) + "\n")
    return json_path, write_text(out / "compare.html", page("slopeland compare", _body(comparison)))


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
