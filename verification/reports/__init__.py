"""Stage: reports of a run; this module is the one entry point writing them all, and the run's exit code.

- :mod:`.model` the view every report formats (rows, cells, summary, exit code); :mod:`.terminal` the verdict
  table; :mod:`.junit` JUnit XML; :mod:`.results_json` results.json with provenance; :mod:`.html` the
  traceability report; :mod:`.plots` per-scenario PNG plots.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from time import perf_counter
from typing import Any

from slopeland.verification.monitors.results import RunResults
from slopeland.verification.reports.html import write_html
from slopeland.verification.reports.junit import write_junit
from slopeland.verification.reports.model import RequirementInfo, build_view, exit_code, safe_name
from slopeland.verification.reports.plots import ScenarioPlotter
from slopeland.verification.reports.results_json import write_results_json

__all__ = ["exit_code", "write_plots", "write_reports"]


def write_reports(
    out_dir: str | Path, results: RunResults, requirements_meta: Sequence[Any], *, plots: bool = True
) -> dict[str, Path]:
    """Write ``junit.xml``, ``results.json``, ``plots/*.png`` and ``report.html`` into ``out_dir``.

    Returns the paths under keys ``junit``, ``json``, ``html`` and ``plot:<scenario id>``. Adds
    ``timings_s["plots"]`` and ``timings_s["reports"]`` (JUnit + HTML + JSON) to ``results``. The
    machine-readable files are written first, so they survive a failing plot; results.json is rewritten last
    with all timings.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    start = perf_counter()
    paths = {
        "junit": write_junit(out / "junit.xml", results, requirements_meta),
        "json": write_results_json(out / "results.json", results, requirements_meta),
    }
    reports_s = perf_counter() - start
    plot_paths: dict[str, Path] = {}
    if plots:
        start = perf_counter()
        plot_paths = write_plots(out / "plots", results, requirements_meta)
        results.timings_s["plots"] = perf_counter() - start
    start = perf_counter()
    paths["html"] = write_html(out / "report.html", results, requirements_meta, plot_paths)
    results.timings_s["reports"] = reports_s + perf_counter() - start
    write_results_json(paths["json"], results, requirements_meta)
    return paths | {f"plot:{sid}": p for sid, p in plot_paths.items()}


def write_plots(plot_dir: str | Path, results: RunResults, requirements_meta: Sequence[Any]) -> dict[str, Path]:
    """One PNG per scenario with a trace, named ``<key>_<scenario id>.png``; returns scenario id -> path."""
    plot_dir = Path(plot_dir)
    plot_dir.mkdir(parents=True, exist_ok=True)
    keys = build_view(results, requirements_meta).keys
    hints = {info.id: info.check for info in map(RequirementInfo.of, requirements_meta)}
    plotter = ScenarioPlotter()
    return {
        s.scenario_id: plotter.plot(
            s.trace, plot_dir / f"{keys[s.scenario_id]}_{safe_name(s.scenario_id)}.png", s.verdicts, hints
        )
        for s in results.scenarios
        if s.trace is not None and len(s.trace) > 1
    }
