"""The paper's Tables 1 and 2 (and Fig. 4's drifts) with our numbers beside the published ones, as rows and Markdown.

Rows are plain dicts (what ``paper.json`` holds); a value we could not compute (run errored, no touchdown) is
None and prints as ``n/a``. Ratio columns are ours / paper, difference columns ours - paper. The extra columns the
paper does not report are the runner's touchdown metrics: ``vz_touchdown`` (world vertical velocity),
``vy_touchdown`` (lateral velocity) and ``t_touchdown``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .reference import (
    CONTROLLERS,
    FIG4_DRIFT_OFF_APPROX_M,
    SETPOINTS_PER_S,
    SLOPES_DEG,
    TABLE1_RMSE_DIV,
    TABLE2,
    flat_id,
    slope_id,
)
from .runs import PaperRuns

Row = dict[str, Any]
_EXTRA = ("vz_touchdown", "vy_touchdown", "t_touchdown")


def _ratio(ours: float | None, paper: float) -> float | None:
    return None if ours is None else ours / paper


def _diff(ours: float | None, paper: float) -> float | None:
    return None if ours is None else ours - paper


def table1_rows(runs: PaperRuns) -> list[Row]:
    """Table 1: RMSE of divergence tracking on horizontal terrain, per controller and setpoint."""
    rows = []
    for controller in CONTROLLERS:
        for i, sp in enumerate(SETPOINTS_PER_S):
            sid = flat_id(sp, controller)
            ours, paper = runs.metric(sid, "rmse_div"), TABLE1_RMSE_DIV[controller][i]
            row = {"controller": controller, "setpoint_per_s": sp, "scenario": sid}
            row |= {"rmse_div": ours, "rmse_div_paper": paper, "rmse_div_ratio": _ratio(ours, paper)}
            rows.append(row | {k: runs.metric(sid, k) for k in _EXTRA})
    return rows


def table2_rows(runs: PaperRuns) -> list[Row]:
    """Table 2: RMSE of y2, final roll angle and lateral drift on slopes at -0.2 1/s, per controller and slope."""
    rows = []
    for controller in CONTROLLERS:
        for i, slope in enumerate(SLOPES_DEG):
            sid = slope_id(slope, controller)
            row: Row = {"controller": controller, "slope_deg": slope, "scenario": sid}
            for metric, values in TABLE2[controller].items():
                ours, paper = runs.metric(sid, metric), values[i]
                compare = _ratio if metric == "rmse_y2" else _diff
                suffix = "ratio" if metric == "rmse_y2" else "diff"
                row |= {metric: ours, f"{metric}_paper": paper, f"{metric}_{suffix}": compare(ours, paper)}
            rows.append(row | {k: runs.metric(sid, k) for k in _EXTRA})
    return rows


def fig4_rows(runs: PaperRuns) -> list[Row]:
    """Fig. 4: INDI drift with the paper's compensation and without it, per slope (paper values approximate)."""
    rows = []
    for i, slope in enumerate(SLOPES_DEG):
        on, off = slope_id(slope, "indi"), slope_id(slope, "indi", drift_off=True)
        rows.append(
            {
                "slope_deg": slope,
                "scenario": off,
                "y_drift_compensated": runs.metric(on, "y_drift"),
                "y_drift": runs.metric(off, "y_drift"),
                "y_drift_paper_approx": FIG4_DRIFT_OFF_APPROX_M[i],
            }
            | {k: runs.metric(off, k) for k in _EXTRA}
        )
    return rows


def _fmt(value: Any, spec: str) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, str):
        return value.replace("|", "\\|")  # a bare pipe would split the Markdown cell
    return format(value, spec)


Column = tuple[str, str, str]  # header, row key, format spec


def markdown_table(rows: Sequence[Row], columns: Sequence[Column]) -> str:
    """A GitHub Markdown table of ``rows`` with the given (header, key, format) columns."""
    lines = ["| " + " | ".join(c[0] for c in columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(_fmt(row.get(key), spec) for _, key, spec in columns) + " |" for row in rows]
    return "\n".join(lines)


_TOUCHDOWN_COLUMNS: tuple[Column, ...] = (
    ("vZ td [m/s]", "vz_touchdown", ".3f"),
    ("vY td [m/s]", "vy_touchdown", ".3f"),
    ("t td [s]", "t_touchdown", ".2f"),
)
TABLE1_COLUMNS: tuple[Column, ...] = (
    ("controller", "controller", "s"),
    ("setpoint [1/s]", "setpoint_per_s", "g"),
    ("RMSE ours [1/s]", "rmse_div", ".4f"),
    ("RMSE paper [1/s]", "rmse_div_paper", ".4f"),
    ("ours/paper", "rmse_div_ratio", ".2f"),
    *_TOUCHDOWN_COLUMNS,
)
TABLE2_COLUMNS: tuple[Column, ...] = (
    ("controller", "controller", "s"),
    ("slope [deg]", "slope_deg", "g"),
    ("RMSE y2 ours [1/s]", "rmse_y2", ".4f"),
    ("paper", "rmse_y2_paper", ".4f"),
    ("ours/paper", "rmse_y2_ratio", ".2f"),
    ("phi_f ours [deg]", "phi_touchdown_deg", ".1f"),
    ("paper", "phi_touchdown_deg_paper", ".1f"),
    ("diff", "phi_touchdown_deg_diff", "+.1f"),
    ("Y_drift ours [m]", "y_drift", ".2f"),
    ("paper", "y_drift_paper", ".2f"),
    ("diff", "y_drift_diff", "+.2f"),
    *_TOUCHDOWN_COLUMNS,
)
FIG4_COLUMNS: tuple[Column, ...] = (
    ("slope [deg]", "slope_deg", "g"),
    ("Y_drift compensated [m]", "y_drift_compensated", ".2f"),
    ("Y_drift off, ours [m]", "y_drift", ".1f"),
    ("off, paper (read off Fig. 4) [m]", "y_drift_paper_approx", ".0f"),
    *_TOUCHDOWN_COLUMNS,
)
CLAIM_COLUMNS: tuple[Column, ...] = (
    ("claim id", "id", "s"),
    ("paper's claim", "statement", "s"),
    ("holds", "verdict", "s"),
    ("deciding numbers", "evidence", "s"),
)


def _section(title: str, body: str) -> str:
    return f"## {title}\n\n{body}\n"


def _claim_rows(claims: Sequence[Row]) -> list[Row]:
    return [{**c, "id": f"`{c['id']}`", "verdict": "holds" if c["holds"] else "does not hold"} for c in claims]


def _failures(report: Row) -> str:
    lines = [
        f"- `{sid}`: " + (", ".join(failed) if failed else "all applicable requirements hold")
        for sid, failed in report["failed_requirements"].items()
    ]
    return "\n".join(lines)


FIGURE_CAPTIONS = {
    "fig2_horizontal.png": "Fig. 2: horizontal terrain, INDI at the three setpoints (h, hdot, y1, u1)",
    "fig3_slopes.png": "Fig. 3: slopes 10/20/30 deg, INDI at -0.2 1/s (h, phi with alpha, y2, u1, u2)",
    "fig4_trajectories.png": "Fig. 4: trajectories over the terrain, with and without drift compensation",
}
"""Caption of each figure ``paper.md`` shows (by file name, beside it in the output folder)."""


def markdown_report(report: Row, figures: Sequence[str] = ()) -> str:
    """``paper.md``: the three comparison tables, the claims, the requirement failures per landing, and the
    ``figures`` (file names beside paper.md) as images with their captions."""
    definitions: list[str] = [f"- `{c['id']}`: {c['definition']}" for c in report["claims"]]
    parts: list[str] = [
        "# Reproduction of Ho & Zhou (IAC 2025): ours vs published\n",
        _section(
            "Table 1: RMSE of divergence tracking, horizontal terrain",
            markdown_table(report["table1"], TABLE1_COLUMNS),
        ),
        _section(
            "Table 2: sloped terrain at -0.2 1/s, with drift compensation",
            markdown_table(report["table2"], TABLE2_COLUMNS),
        ),
        _section(
            "Fig. 4: INDI lateral drift with and without drift compensation",
            markdown_table(report["fig4_drift_off"], FIG4_COLUMNS),
        ),
        _section("Claims", markdown_table(_claim_rows(report["claims"]), CLAIM_COLUMNS)),
        _section("Claim definitions", "\n".join(definitions)),
        _section("Requirements that failed (slopeland verify's monitors)", _failures(report)),
    ]
    if figures:
        images = [
            f"![{FIGURE_CAPTIONS.get(name, name)}]({name})\n\n*{FIGURE_CAPTIONS.get(name, name)}*" for name in figures
        ]
        parts.append(_section("Figures (ours)", "\n\n".join(images)))
    return "\n".join(parts)
