"""Stage: reports of a run; this module is the one entry point writing them all, and the run's exit code.

- :mod:`.model` the view every report formats (rows, cells, statuses, summary, exit code); :mod:`.terminal` the
  verdict table; :mod:`.junit` JUnit XML; :mod:`.results_json` results.json with provenance; :mod:`.html` the
  traceability report on :mod:`.page` (the shared self-contained page); :mod:`.plots` per-scenario PNG plots,
  :mod:`.requirement_plots` one per failed requirement; :mod:`.compare` / :mod:`.compare_html` two runs
  compared; :mod:`.manifest` the output folder's list of the files a run wrote.

The writers are imported where they write (matplotlib only where plots are drawn), so a command that only needs
the view or the manifest (``slopeland run``) does not pay their imports.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from time import perf_counter
from typing import TYPE_CHECKING, Any

from ..monitors.results import RunResults
from ..outdir import ensure_folder
from .model import (
    ReportView,
    RequirementInfo,
    build_view,
    exit_code,
    plot_name,
    safe_name,
    summarize,
)

if TYPE_CHECKING:
    from ..monitors.checked import CheckedSignal
    from .requirement_plots import Failing

__all__ = ["ReportSet", "checks_of", "exit_code", "overlays", "write_plots", "write_reports"]


@dataclass
class ReportSet:
    """What :func:`write_reports` wrote and said: the paths (keys ``junit``, ``json``, ``html``, ``plot:<scenario
    id>``, ``requirement plot:<requirement id>``, with a comparison ``compare json`` and ``compare html``), the
    terminal verdict table, the run's exit code (the comparison's with ``against``) and the comparison's table."""

    paths: dict[str, Path]
    table: str
    exit_code: int
    comparison: str | None = None


def write_reports(out_dir: str | Path, results: RunResults, requirements_meta: Sequence[Any], *, plots: bool = True,
                  junit_strict: bool = False, title: str = "slopeland verify",
                  scenario_plots: Mapping[str, Path] | None = None,
                  requirement_plots: Mapping[str, Path] | None = None, foreign: Sequence[str] = (),
                  against: Any = None, interval: Any = None, view: ReportView | None = None,
                  claim: Any = None) -> ReportSet:  # fmt: skip
    """The one entry writing a run's reports into ``out_dir``, from one view of the run (built once):
    ``junit.xml``, ``results.json``, ``plots/*.png`` and ``report.html`` (titled ``title``), the terminal verdict
    table, and with ``against`` (a loaded run, :func:`~.compare.load_run`) ``compare.json`` / ``compare.html``
    with pass rates compared by ``interval``.

    ``scenario_plots``: per-scenario plots already drawn (by the workers), scenario id -> path; the others are
    drawn here; ``requirement_plots``: the failed requirements' overlays already drawn (:func:`overlays`),
    requirement id -> path (None: drawn here); ``view``: the view of ``results`` when the caller built it;
    ``claim``: the output folder's claim (with ``against``: the signal overlays of the changed pairs are claimed
    through it, then drawn; None: not drawn);
    ``foreign``: files in ``out_dir`` slopeland did not write (the page lists them). Adds
    ``timings_s["plots"]`` and ``timings_s["reports"]`` (JUnit + HTML + JSON) to ``results``. The
    machine-readable files are written first, so they survive a failing plot; results.json is rewritten last
    with all timings.
    """
    from .html import write_html
    from .junit import write_junit
    from .results_json import write_results_json
    from .terminal import verdict_table

    out = ensure_folder(out_dir)
    start = perf_counter()
    view = build_view(results, requirements_meta) if view is None else view
    paths = {
        "junit": write_junit(out / "junit.xml", results, requirements_meta, strict=junit_strict, view=view),
        "json": write_results_json(out / "results.json", results, requirements_meta, view=view),
    }
    comparison = compared = None
    if against is not None:  # (before the page, which says so: the verdicts are in results.json already)
        from .compare import load_run, run_comparison

        comparison, compared, written = run_comparison(against, load_run(paths["json"]), out, interval=interval,
                                                       claim=claim)  # fmt: skip
        paths |= {"compare json": written[0], "compare html": written[1]}
        paths |= {f"signal overlay:{d.plot}": out / d.plot for d in comparison.signals if d.plot}
    reports_s = perf_counter() - start
    drawn = _write_all_plots(out, results, requirements_meta, view, (scenario_plots, requirement_plots)) if plots \
        else ({}, {})  # fmt: skip
    start = perf_counter()
    paths["html"] = write_html(out / "report.html", results, requirements_meta, drawn[0], requirement_plots=drawn[1],
                               title=title, view=view, foreign=foreign, comparison=comparison)  # fmt: skip
    results.timings_s["reports"] = reports_s + perf_counter() - start
    write_results_json(paths["json"], results, requirements_meta, view=view)
    paths |= {f"plot:{sid}": p for sid, p in drawn[0].items()} | {f"requirement plot:{rid}": p
                                                                  for rid, p in drawn[1].items()}  # fmt: skip
    exit_code = summarize(results, view).exit_code if comparison is None else comparison.exit_code
    return ReportSet(paths, verdict_table(results, requirements_meta, view=view), exit_code, compared)


def _write_all_plots(out: Path, results: RunResults, requirements_meta: Sequence[Any], view: ReportView,
                     drawn: tuple[Mapping[str, Path] | None, Mapping[str, Path] | None],
                     ) -> tuple[dict[str, Path], dict[str, Path]]:  # fmt: skip
    """The scenario plots and the failed requirements' plots, those not ``drawn`` yet (scenario plots, overlays)
    drawn here; adds ``timings_s["plots"]``."""
    start = perf_counter()
    checks = checks_of(requirements_meta)
    plot_paths = dict(drawn[0] or {})
    missing = RunResults([s for s in results.scenarios if s.scenario_id not in plot_paths])
    plot_paths |= write_plots(out, missing, requirements_meta, keys=view.keys, checks=checks)
    requirement_plots = dict(drawn[1]) if drawn[1] is not None else write_requirement_plots(
        out / "plots", results, requirements_meta, view=view, checks=checks)  # fmt: skip
    results.timings_s["plots"] = perf_counter() - start
    return plot_paths, requirement_plots


def checks_of(requirements_meta: Sequence[Any]) -> dict[str, list[CheckedSignal]]:
    """The checked signals of each requirement (loaded ones; plain metadata has none) by id."""
    from ..monitors.checked import checked_signals
    from ..monitors.requirements import Requirement

    return {r.id: checked_signals(r) for r in requirements_meta if isinstance(r, Requirement)}


def write_plots(out_dir: str | Path, results: RunResults, requirements_meta: Sequence[Any], *,
                keys: Mapping[str, str] | None = None,
                checks: Mapping[str, list[CheckedSignal]] | None = None) -> dict[str, Path]:  # fmt: skip
    """One PNG per scenario with a trace, ``out_dir/plots/<key>_<scenario id>.png``; returns scenario id -> path.

    ``keys`` (scenario id -> key) and ``checks`` (requirement id -> checked signals) are derived when not given.
    """
    with_trace = [s for s in results.scenarios if s.trace is not None and len(s.trace) > 1]
    if not with_trace:
        return {}
    from .plots import ScenarioPlotter  # (matplotlib: only where plots are drawn)

    keys = keys or build_view(results, requirements_meta).keys
    hints = {info.id: info.check for info in map(RequirementInfo.of, requirements_meta)}
    checks = checks_of(requirements_meta) if checks is None else checks
    plotter = ScenarioPlotter()
    return {
        s.scenario_id: plotter.plot(
            s.trace, Path(out_dir) / plot_name(keys[s.scenario_id], s.scenario_id), s.verdicts, hints, checks
        )
        for s in with_trace
    }


def write_requirement_plots(plot_dir: str | Path, results: RunResults, requirements_meta: Sequence[Any], *,
                            view: ReportView | None = None,
                            checks: Mapping[str, list[CheckedSignal]] | None = None) -> dict[str, Path]:  # fmt: skip
    """One PNG per failed requirement with checked signals, ``requirement_<id>.png``; requirement id -> path.

    ``view`` (of ``results``) and ``checks`` (requirement id -> checked signals) are derived when not given.
    """
    from .requirement_plots import plot_requirement

    view = build_view(results, requirements_meta) if view is None else view
    checks = checks_of(requirements_meta) if checks is None else checks
    return {rid: plot_requirement(path, title, checks[rid], failing)
            for rid, (path, title, failing) in overlays(view, checks, plot_dir).items()}  # fmt: skip


def overlays(view: ReportView, checks: Mapping[str, list[CheckedSignal]],
             plot_dir: str | Path) -> dict[str, tuple[Path, str, list[Failing]]]:  # fmt: skip
    """The overlay of every failed requirement with checked signals, in requirement order: its PNG in
    ``plot_dir`` (``requirement_<id>.png``), its title and its failing scenarios with traces (label, trace,
    verdict)."""
    failing: dict[str, list[Failing]] = {}
    for r, s, verdict in view.failed():
        if s.trace is not None and len(s.trace) > 1:
            failing.setdefault(r.id, []).append((f"{view.marked_key(s)} {s.scenario_id}", s.trace, verdict))
    return {r.id: (Path(plot_dir) / f"requirement_{safe_name(r.id)}.png",
                   f"{r.id}: {r.title}  ({len(failing[r.id])} failing; * = baseline)", failing[r.id])
            for r in view.requirements if failing.get(r.id) and checks.get(r.id)}  # fmt: skip
