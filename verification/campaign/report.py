"""The campaign's own report: ``campaign.html``, margin histograms and sensitivity plots (one of each per requirement).

Drawn from the summary document (:func:`~slopeland.verification.campaign.summary.summarize_records`) and the
records; no pyplot (Agg canvas, matplotlib imported where a figure is drawn). Not-evaluable failures (no margin)
are counted and drawn everywhere: a bar of their own beside each histogram, a band below each sensitivity panel, a
column of every table. Each plot is a :class:`~slopeland.verification.engine.Figure` (:func:`record_figures`: its
data taken from the records here, drawn by :func:`histogram` / :func:`sensitivity` on the workers in parallel, or in
this process by :func:`write_histograms` / :func:`write_sensitivity`). The page is one self-contained file
(:mod:`slopeland.verification.reports.page`: images inline, plain JavaScript filters).
"""

from __future__ import annotations

import functools
import html
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..engine import Figure, draw
from ..outdir import ensure_folder, write_text
from ..reports.lean_axes import lean
from ..reports.model import safe_name
from ..reports.page import details, filter_bar, image, page
from ..reports.png import save_png
from .summary import verdicts_by_requirement

__all__ = ["histogram", "record_figures", "sensitivity", "write_campaign_html", "write_histograms",
           "write_sensitivity"]  # fmt: skip

PASS_COLOUR, FAIL_COLOUR, NE_COLOUR = "#4c9a4c", "#c23b3b", "#6d1010"
KINDS = {"histogram": "histograms", "sensitivity": "sensitivity"}
"""The record figures: kind -> the folder of a campaign's output holding one PNG of it per requirement."""


def _rate_title(row: Mapping[str, Any]) -> str:
    rate = row["pass_rate"]
    lo, hi = row["wilson95"]
    rate_text = "n/a" if rate is None else f"{100 * rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
    return (f"{row['id']}: pass {rate_text} of {row['scenarios']}; fail {row['failed_with_margin']} with margin, "
            f"{row['not_evaluable']} not evaluable")  # fmt: skip


def record_figures(folders: Mapping[str, Path], records: Sequence[Mapping[str, Any]],
                   summary: Mapping[str, Any]) -> list[Figure]:  # fmt: skip
    """The histogram and the sensitivity plot of every requirement with verdicts, each with its data, named
    ``<kind> <requirement id>``; ``folders``: kind (of :data:`KINDS`) -> where its PNGs go (``<id>.png``), only
    the kinds given."""
    by_requirement = verdicts_by_requirement(records)
    parameters = _numeric_parameters(records)
    by_index = {int(r["index"]): i for i, r in enumerate(records)}
    columns = {name: np.array([_number((r.get("values") or {}).get(name)) for r in records]) for name in parameters}
    figures = []
    for row in summary["requirements"]:
        pairs = by_requirement.get(row["id"])
        if not pairs:
            continue
        margin = np.array([np.nan if v["margin"] is None else float(v["margin"]) for _, v in pairs])
        passed = np.array([bool(v["passed"]) for _, v in pairs])
        title = {k: row[k] for k in ("id", "pass_rate", "wilson95", "scenarios", "failed_with_margin",
                                     "not_evaluable", "unit")}  # fmt: skip
        path = {kind: Path(folder) / f"{safe_name(row['id'])}.png" for kind, folder in folders.items()}
        if "histogram" in folders:
            figures.append(Figure(f"histogram {row['id']}", path["histogram"], histogram, (title, margin)))
        if "sensitivity" in folders and parameters:
            rows_of = np.array([by_index[int(r["index"])] for r, _ in pairs])
            x = {name: columns[name][rows_of] for name in parameters}
            args = (title, x, margin, passed)
            figures.append(Figure(f"sensitivity {row['id']}", path["sensitivity"], sensitivity, args, cost=2.0))
    return figures


def _drawn(out_dir: str | Path, records: Sequence[Mapping[str, Any]], summary: Mapping[str, Any],
           kind: str) -> dict[str, Path]:  # fmt: skip
    """The ``kind`` figure of every requirement drawn in this process into ``out_dir``: requirement id -> PNG."""
    figures = record_figures({kind: ensure_folder(out_dir)}, records, summary)
    drawn = draw(figures)
    return {f.name.split(" ", 1)[1]: drawn[f.name] for f in figures if f.name in drawn}


def write_histograms(out_dir: str | Path, records: Sequence[Mapping[str, Any]],
                     summary: Mapping[str, Any]) -> dict[str, Path]:  # fmt: skip
    """One PNG per requirement in ``out_dir``, drawn here: margin histogram (pass green, fail red, boundary at 0) and
    a not-evaluable bar; requirement id -> path."""
    return _drawn(out_dir, records, summary, "histogram")


def write_sensitivity(out_dir: str | Path, records: Sequence[Mapping[str, Any]],
                      summary: Mapping[str, Any]) -> dict[str, Path]:  # fmt: skip
    """One PNG per requirement in ``out_dir``, drawn here: its margin against each dispersed parameter;
    requirement id -> path."""
    return _drawn(out_dir, records, summary, "sensitivity")


@functools.lru_cache(maxsize=1)
def _histogram_layout() -> tuple[Any, Any, Any, list]:
    """This process's histogram figure (the not-evaluable bar's axes, the margins' axes), laid out once; the list
    holds the artists of the last requirement drawn."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as PlotFigure

    fig = PlotFigure(figsize=(7.0, 3.2), dpi=80)
    FigureCanvasAgg(fig)
    bar_ax, ax = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": [1, 7], "wspace": 0.04})
    ax.axvline(0.0, color="k", lw=1.0)
    bar_ax.set_xticks([0], ["not\nevaluable"], fontsize=8)
    bar_ax.set_ylabel("scenarios")
    ax.set_xlabel("margin")  # each requirement's unit added when drawn
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.2, top=0.87)
    lean((bar_ax, ax))
    return fig, bar_ax, ax, []


def histogram(path: Path, row: Mapping[str, Any], margin: np.ndarray) -> Path:
    """Draw one requirement's margin histogram (``margin``: NaN where not evaluable) into ``path``."""
    fig, bar_ax, ax, drawn = _histogram_layout()
    for artist in drawn:  # the previous requirement's
        artist.remove()
    for axes in (ax, bar_ax):
        axes.relim()
    values = margin[np.isfinite(margin)]
    drawn[:] = bar_ax.bar([0], [row["not_evaluable"]], color=NE_COLOUR, hatch="//", width=0.6).patches
    if values.size:  # one filled step patch per class (ax.hist's 40 bar patches each took half the drawing time)
        for subset, colour in ((values[values >= 0], PASS_COLOUR), (values[values < 0], FAIL_COLOUR)):
            counts, edges = np.histogram(subset, bins=40, range=_range(values))
            drawn.append(ax.stairs(counts, edges, fill=True, color=colour))
    unit = f" [{row['unit']}]" if row["unit"] else ""
    ax.set_xlabel(f"margin{unit}   (green: pass, red: fail)")  # the key in the label: a legend could cover a bar
    fig.suptitle(_rate_title(row), fontsize=9, x=0.02, ha="left")
    return save_png(fig, path)


def _range(values: np.ndarray) -> tuple[float, float]:
    lo, hi = float(values.min()), float(values.max())
    if lo == hi:
        lo, hi = lo - 0.5, hi + 0.5
    return min(lo, 0.0), max(hi, 0.0)


def parameter_label(name: str) -> str:
    """A dispersed field with its unit: a plant parameter's from the plant contract (``plant.m [kg]``, ``plant.Ixx
    [kg.m2]``; its recorded value is the one flown, not the factor); other fields carry theirs in the name
    (``slope_deg``, ``sensors.camera_delay_s``)."""
    from ...fmus.variables import BY_NAME

    variable = BY_NAME.get(name.removeprefix("plant.")) if name.startswith("plant.") else None
    return f"{name} [{variable.unit}]" if variable is not None and variable.unit else name


def _numeric_parameters(records: Sequence[Mapping[str, Any]]) -> list[str]:
    """The dispersed parameters with numeric values that vary across the records."""
    names: dict[str, set] = {}
    for r in records:
        for name, value in (r.get("values") or {}).items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                names.setdefault(name, set()).add(value)
    return [name for name, seen in names.items() if len(seen) > 1]


@functools.lru_cache(maxsize=1)
def _sensitivity_layout(parameters: tuple[str, ...]) -> tuple[Any, list[_Panel]]:
    """This process's sensitivity figure for ``parameters``, laid out once with every artist in place, refilled
    per requirement."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as PlotFigure

    cols = min(4, len(parameters))
    rows = -(-len(parameters) // cols)
    fig = PlotFigure(figsize=(3.3 * cols, 2.5 * rows + 0.5), dpi=72)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, sharey=True).ravel()
    for ax in axes[len(parameters) :]:
        ax.axis("off")
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.12 / rows + 0.04, top=1 - 0.5 / (2.5 * rows + 0.5),
                        hspace=0.55, wspace=0.08)  # fmt: skip
    panels = [_Panel.of(ax, name) for ax, name in zip(axes, parameters, strict=False)]
    lean(axes)
    return fig, panels


def sensitivity(path: Path, row: Mapping[str, Any], x: Mapping[str, np.ndarray], margin: np.ndarray,
                passed: np.ndarray) -> Path:  # fmt: skip
    """Draw one requirement's margin against each dispersed parameter (``x``: name -> values; failures red; no
    margin, NaN: x marks in a band below the others) into ``path``."""
    fig, panels = _sensitivity_layout(tuple(x))
    band = _not_evaluable_band(margin)
    for panel, values in zip(panels, x.values(), strict=True):
        panel.fill(values, margin, passed, row["unit"], band)
    finite = margin[np.isfinite(margin)]
    top = max(float(finite.max()) if finite.size else 0.0, 0.0)
    panels[0].ax.set_ylim(*_padded(band[0], top))  # the panels share y: set once for all
    fig.suptitle(_rate_title(row) + "  (red: fail; x below the dashed line: not evaluable)", fontsize=9,
                 x=0.01, ha="left")  # fmt: skip
    return save_png(fig, path)


def _padded(lo: float, hi: float) -> tuple[float, float]:
    """Axis limits showing [lo, hi] with 5 % to spare on each side (a single value: +-0.5 around it)."""
    pad = 0.05 * (hi - lo) if hi > lo else 0.5
    return lo - pad, hi + pad


def _not_evaluable_band(margin: np.ndarray) -> tuple[float, float]:
    """Where a sensitivity plot marks the not-evaluable failures (NaN margin): their height below every margin
    and the dashed line between them and the margins."""
    finite = margin[np.isfinite(margin)]
    low = float(finite.min()) if finite.size else 0.0
    span = (float(finite.max()) - low if finite.size else 0.0) or 1.0
    return low - 0.15 * span, low - 0.08 * span


def _number(value: Any) -> float:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else np.nan


@dataclass(frozen=True)
class _Panel:
    """One sensitivity panel with its artists: passes, failures, not-evaluable marks, the zero line and the line
    above the not-evaluable band."""

    ax: Any
    passes: Any
    failures: Any
    not_evaluable: Any
    separator: Any

    @classmethod
    def of(cls, ax: Any, name: str) -> _Panel:
        # markers of a line, not a scatter: Agg stamps one marker image (a scatter's path collection measured the
        # circle's Bezier extents per draw; 35-40 % of the figure's drawing time)
        (passes,) = ax.plot([], [], "o", ms=6**0.5, color=PASS_COLOUR, mew=0)
        (failures,) = ax.plot([], [], "o", ms=8**0.5, color=FAIL_COLOUR, mew=0)
        (marks,) = ax.plot([], [], "x", ms=14**0.5, color=NE_COLOUR, mew=0.8)
        ax.axhline(0.0, color="k", lw=0.8)
        panel = cls(ax, passes, failures, marks, ax.axhline(0.0, color="0.5", lw=0.6, ls="--"))
        ax.set_xlabel(parameter_label(name), fontsize=8)
        if ax.get_subplotspec().is_first_col():
            ax.set_ylabel("margin", fontsize=8)  # each requirement's unit added when filled
        ax.tick_params(labelsize=7)
        return panel

    def fill(self, x: np.ndarray, margin: np.ndarray, passed: np.ndarray, unit: str,
             band: tuple[float, float]) -> None:  # fmt: skip
        """One requirement's passes, failures and not-evaluable failures (NaN margin, marked at ``band``'s height
        below the others, its dashed line above them; margins in ``unit``) against this panel's parameter ``x``;
        the x limits fitted to ``x`` (y: shared, set once)."""
        if self.ax.get_subplotspec().is_first_col():
            self.ax.set_ylabel(f"margin [{unit}]" if unit else "margin", fontsize=8)
        finite = np.isfinite(margin)
        self.passes.set_data(x[finite & passed], margin[finite & passed])
        self.failures.set_data(x[finite & ~passed], margin[finite & ~passed])
        self.not_evaluable.set_data(x[~finite], np.full(int((~finite).sum()), band[0]))
        self.separator.set_visible(bool((~finite).any()))
        self.separator.set_ydata([band[1]] * 2)
        shown = x[np.isfinite(x)]
        if shown.size:
            self.ax.set_xlim(*_padded(float(shown.min()), float(shown.max())))


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f} %"


def write_campaign_html(path: str | Path, summary: Mapping[str, Any], meta: Mapping[str, Any],
                        images: Mapping[str, Mapping[str, Path]], report_link: str | None,
                        files: Mapping[int, Mapping[str, str]] | None = None) -> Path:  # fmt: skip
    """``campaign.html``: summary, pass rates with intervals, per requirement the histogram, sensitivity and
    worst scenarios (dispersed values, replay commands, links to their re-simulated plot, recording and trace),
    errors. ``images``: kind -> requirement id -> PNG; ``files``: draw index -> kind -> path relative to the
    page (:func:`~.finish.kept_files`)."""
    path = Path(path)
    body = [
        *_head(summary, meta, report_link),
        filter_bar(None, gating=False, statuses=False),
        *_pass_rates(summary),
        *_requirement_sections(summary, images, files or {}),
        *_errors(summary),
    ]
    return write_text(path, page(f"campaign {meta['name']}", body))


def _head(summary: Mapping[str, Any], meta: Mapping[str, Any], report_link: str | None) -> list[str]:
    e = html.escape
    must = summary["all_must_passed"]
    code = 0 if must["passed"] == must["scenarios"] and not summary["errored"] else 1
    parts = [
        f"<h1>Campaign {e(str(meta['name']))}</h1>",
        *_partial(meta.get("partial")),
        f"<p>{e(str(meta.get('description', '')))}</p>",
        f"<div class='banner exit{code}'>{summary['scenarios']} scenarios: {summary['completed']} completed, "
        f"{summary['errored']} errored. Every must requirement held on {must['passed']} of {must['scenarios']} "
        f"completed scenarios ({_pct(must['pass_rate'])}, Wilson 95 % [{_pct(must['wilson95'][0])}, "
        f"{_pct(must['wilson95'][1])}]).</div>",
    ]
    for name, group in summary.get("groups", {}).items():
        lo, hi = group["wilson95"]
        parts.append(f"<p>Jointly, all of <code>{e(name)}</code>: {group['passed']} of {group['scenarios']} "
                     f"({_pct(group['pass_rate'])}, Wilson 95 % [{_pct(lo)}, {_pct(hi)}]; errored and "
                     "not-evaluable landings count as failures).</p>")  # fmt: skip
    if report_link:
        parts.append(f"<p>Failures and worst cases re-simulated with traces, plots and recordings: "
                     f"<a href='{e(report_link)}'>{e(report_link)}</a>.</p>")  # fmt: skip
    return parts


def _partial(reason: str | None) -> list[str]:
    """The partial-run line (an interrupted campaign), or nothing."""
    return [f"<p style='background:#fff1c9'><strong>PARTIAL</strong>: {html.escape(reason)}.</p>"] if reason else []


def _pass_rates(summary: Mapping[str, Any]) -> list[str]:
    e = html.escape
    parts = ["<h2 id='rates'>Pass rates</h2><table><tr><th>requirement</th><th>sev</th><th>passed</th>"
             "<th>failed with margin</th><th>not evaluable</th><th>errored</th><th>pass rate</th><th>Wilson 95 %</th>"
             "<th>margin min / median</th><th>worst case</th></tr>"]  # fmt: skip
    for row in summary["requirements"]:
        m = row["margins"]
        margin_text = "n/a" if m["count"] == 0 else f"{m['min']:+.4g} / {m['median']:+.4g} {row['unit']}"
        lo, hi = row["wilson95"]
        worst = row["worst"][0] if row["worst"] else None
        worst_text = "" if worst is None else f"#{worst['index']} " + _margin(worst["margin"], row["unit"])
        parts.append(
            f"<tr class='filterable' data-req='{e(row['id'])}' data-sev='{e(row['severity'])}'>"
            f"<td><a href='#{e(safe_name(row['id']))}'>{e(row['id'])}</a> {e(row['title'])}</td>"
            f"<td>{e(row['severity'])}</td><td class='num'>{row['passed']}/{row['scenarios']}</td>"
            f"<td class='num'>{row['failed_with_margin']}</td><td class='num'>{row['not_evaluable']}</td>"
            f"<td class='num'>{row['errored']}</td><td class='num'>{_pct(row['pass_rate'])}</td>"
            f"<td class='num'>[{_pct(lo)}, {_pct(hi)}]</td><td class='num'>{e(margin_text)}</td>"
            f"<td>{e(worst_text)}</td></tr>"
        )
    parts.append("</table>")
    return parts


def _margin(margin: float | None, unit: str) -> str:
    return "not evaluable" if margin is None else f"{margin:+.6g} {unit}".rstrip()


def _requirement_sections(summary: Mapping[str, Any], images: Mapping[str, Mapping[str, Path]],
                          files: Mapping[int, Mapping[str, str]]) -> list[str]:  # fmt: skip
    e = html.escape
    parts = ["<h2 id='requirements'>Requirements: margins, sensitivity, worst scenarios</h2>"]
    for row in summary["requirements"]:
        rid = row["id"]
        content = [f"<p>{image(p, kind + ' of ' + rid)}</p>" for kind in ("histogram", "sensitivity")
                   if (p := images.get(kind, {}).get(rid)) is not None]  # fmt: skip
        content.append(_worst_table(row, files))
        summary_html = (f"<span id='{e(safe_name(row['id']))}'>{e(row['id'])}</span> ({e(row['severity'])}) "
                        f"{e(row['title'])} &mdash; pass {_pct(row['pass_rate'])}, {row['not_evaluable']} not "
                        "evaluable")  # fmt: skip
        attrs = f"class='filterable' data-req='{e(row['id'])}' data-sev='{e(row['severity'])}'"
        parts += details(summary_html, content, attrs=attrs)
    return parts


def _worst_table(row: Mapping[str, Any], files: Mapping[int, Mapping[str, str]]) -> str:
    """The worst scenarios: index, margin, how the run ended, why, the dispersed values, the re-simulated
    landing's files, the replay command (wrapped at its spaces and path separators only)."""
    e = html.escape
    lines = ["<div class='scroll'><table><tr><th>index</th><th>margin</th><th>end</th><th>reason</th>"
             "<th>dispersed values</th><th>files</th><th>replay</th></tr>"]  # fmt: skip
    for w in row["worst"]:
        values = ", ".join(f"{e(name)} = {_value(value)}" for name, value in sorted(w.get("values", {}).items()))
        links = " ".join(f"<a href='{e(rel)}'>{kind}</a>" for kind, rel in files.get(w["index"], {}).items())
        lines.append(
            f"<tr><td class='num'>#{w['index']}</td><td class='num'>{e(_margin(w['margin'], row['unit']))}</td>"
            f"<td>{e(str(w.get('end_reason')))} at {_value(w.get('end_s'))} s</td><td>{e(w['reason'])}</td>"
            f"<td>{values}</td><td>{links or '&ndash;'}</td><td><code class='cmd'>{command_html(w['replay'])}"
            "</code></td></tr>"
        )
    return "".join([*lines, "</table></div>"])


def command_html(command: str) -> str:
    """A shell command escaped for a page, breakable at its spaces and after its path separators only: every
    piece between them is a ``nowrap`` span (a browser would break after the hyphens of ``--index``)."""

    def word(text: str) -> str:
        parts = (p for p in re.split(r"(?<=/)", text) if p)
        return "<wbr>".join(f"<span class='nw'>{html.escape(part)}</span>" for part in parts)

    return " ".join(word(w) for w in command.split(" "))


def _value(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape("" if value is None else str(value))


def _errors(summary: Mapping[str, Any]) -> list[str]:
    e = html.escape
    parts = [f"<h2>Errored scenarios ({summary['errored']})</h2>"]
    if summary["errors"]:
        kinds = ", ".join(f"{k}: {n}" for k, n in summary["error_kinds"].items())
        rows = [f"<tr><td class='num'>{err['index']}</td><td>{e(err['error'])}</td><td><code>{e(err['replay'])}"
                "</code></td></tr>" for err in summary["errors"][:200]]  # fmt: skip
        parts += [f"<p>{e(kinds)}</p>", *details("the errored scenarios (first 200)",
                  ["<table><tr><th>index</th><th>error</th><th>replay</th></tr>", *rows, "</table>"])]  # fmt: skip
    return parts
