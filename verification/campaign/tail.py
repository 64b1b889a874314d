"""Stages 3 and 4 of ``slopeland campaign``: the kept landings re-simulated with traces, plots and recordings
(``report/``) and every figure drawn, both on the sweep's workers in parallel; then every output written from
the records (the kept report, JUnit and results.json over every scenario, with the figures drawn), each stage on
the progress line and timed."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..engine import TIMING_FIELDS, Figure, Keep, Landing, Plan, draw, fly, scenario_result
from ..engine.overlays import overlay_figures
from ..engine.replay import campaign_replay
from ..executors import Executor, pause_at
from ..monitors.results import RunResults, ScenarioResult
from ..reports.model import ReportView, build_view, safe_name
from ..reports.results_json import ARTEFACTS
from .prepare import Prepared
from .report import KINDS, record_figures
from .sweep import records_to_results

__all__ = ["Kept", "RecordReports", "beside", "draw_figures", "kept_report", "mismatches", "record_reports",
           "resimulate", "write_outputs"]  # fmt: skip


@dataclass(frozen=True)
class RecordReports:
    """JUnit XML and results.json over every record, as their content (written by :func:`write_outputs`), and the
    results they show."""

    results: RunResults
    junit: bytes
    json: str


@dataclass
class Kept:
    """The re-simulated landings (index order) as the ``report/`` results with their one view, and the figures
    drawn for the campaign: ``figures`` kind (``histogram``, ``sensitivity``, ``overlay``) -> requirement id ->
    PNG (None: not drawn yet)."""

    landings: list[Landing] = field(default_factory=list)
    results: RunResults | None = None
    view: ReportView | None = None
    figures: dict[str, dict[str, Path]] | None = None
    record_reports: RecordReports | None = None
    """The reports over every record, made beside the drawing (None: made when they are written)."""


def resimulate(prep: Prepared, executor: Executor, indices: list[int], *, recordings: bool, plots: bool,
               steps: Mapping[int, int] | None = None) -> list[Landing]:  # fmt: skip
    """Fly the kept scenarios again into ``report/`` (the previous report removed first) with traces, recordings
    and (``plots``) each scenario's plot drawn by the workers, the longest first (``steps``: each index's steps
    in the sweep), so no worker is left with a long one at the end; the landings in index order."""
    from ..progress import Progress, verdict_flags
    from ..reports.model import plot_name, scenario_keys

    spec = prep.spec
    start = time.perf_counter()
    prep.kept = list(indices)
    prep.folder.clear("report/")  # the previous report (only what slopeland wrote): no mix of two runs
    if not indices:
        return []
    ids = [spec.scenario_id(k) for k in indices]
    prep.plot_names = names = {sid: plot_name(key, sid) for sid, key in scenario_keys(ids, campaign=True).items()}
    requirement_plots = [f"report/plots/requirement_{safe_name(r.id)}.png" for r in prep.checked.requirements]
    prep.folder.claim([*(f"report/{p}" for p in names.values()), *requirement_plots,
                       *(f"report/{kind.format(sid)}" for sid in ids for kind in ARTEFACTS.values())])  # fmt: skip
    keep = Keep(
        trace=True,
        folder=str(prep.out / "report"),
        recordings=recordings,
        plots=names if plots else {},
        only=prep.checked.only,
    )
    progress = Progress(len(indices), label="re-simulating", label_first=True)

    def on_landing(landing: Landing) -> None:
        progress.update(verdict_flags(landing.failed_severities, landing.error is not None), landing.scenario_id)
        pause_at("tail")

    order = sorted(indices, key=lambda k: -(steps or {}).get(k, 0))
    try:
        landings = fly(Plan([(k, spec.scenario(k)) for k in order], prep.checked.inputs, keep), executor, on_landing)
    finally:
        progress.close()
        prep.timings_s["resimulation"] = time.perf_counter() - start
    return sorted(landings, key=lambda landing: landing.index)


def kept_report(prep: Prepared, landings: list[Landing]) -> Kept:
    """The re-simulated landings as ``report/``'s results (the plant parameters flown relabelled with the
    dispersions; provenance added when the report is written) and their view, built once."""
    if not landings:
        return Kept()
    plant = prep.checked.plant
    results = RunResults(_kept_results(prep, landings), kind="campaign",
                         replay={x.scenario_id: campaign_replay(prep.spec.source, x.index, prep.checked.inputs)
                                 for x in landings}, plant_warnings=list(plant.warnings),
                         conformance=plant.conformance)  # fmt: skip
    return Kept(landings, results, build_view(results, prep.checked.requirements))


def draw_figures(prep: Prepared, executor: Executor | None, records: list[dict[str, Any]],
                 summary: Mapping[str, Any], kept: Kept) -> dict[str, dict[str, Path]]:  # fmt: skip
    """Every figure of the campaign (the histograms and sensitivity plots of the records, the failed
    requirements' overlays of the re-simulated scenarios) drawn on ``executor``'s workers in parallel (None: in
    this process), with a progress line; kind -> requirement id -> PNG. Times ``prep.timings_s["plots"]``."""
    from ..outdir import ensure_folder
    from ..progress import Progress

    start = time.perf_counter()
    figures: list[Figure] = record_figures({kind: ensure_folder(prep.out / folder) for kind, folder in KINDS.items()},
                                           records, summary)  # fmt: skip
    if kept.view is not None:
        figures += overlay_figures(kept.view, prep.checked.requirements, prep.out / "report",
                                   prep.checked.inputs.requirements)  # fmt: skip
    progress = Progress(len(figures), label="plots", label_first=True, categories=("not drawn",))
    try:
        drawn = draw(figures, executor, lambda figure, error: progress.update((error is not None,), figure.name))
    finally:
        progress.close()
        prep.timings_s["plots"] = prep.timings_s.get("plots", 0.0) + time.perf_counter() - start
    out: dict[str, dict[str, Path]] = {"histogram": {}, "sensitivity": {}, "overlay": {}}
    for name, path in drawn.items():
        kind, requirement_id = name.split(" ", 1)
        out[kind][requirement_id] = path
    return out


def beside(fn: Callable[..., Any], *args: Any) -> Future:
    """``fn(*args)`` in a daemon thread of this process while it waits for its workers; its future. The thread
    writes nothing (an interrupt never waits for it, nor races it for a file)."""
    future: Future = Future()

    def run() -> None:
        try:
            future.set_result(fn(*args))
        except BaseException as exc:  # handed to whoever waits for the result
            future.set_exception(exc)

    threading.Thread(target=run, name="slopeland-reports", daemon=True).start()
    return future


def record_reports(prep: Prepared, opts: Any, records: list[dict[str, Any]], partial: str | None,
                   provenance: dict[str, Any]) -> RecordReports:  # fmt: skip
    """JUnit and results.json over every record (one view), ``partial`` the reason when interrupted."""
    from ..reports.junit import junit_xml
    from ..reports.results_json import results_json_text

    requirements, plant = prep.checked.requirements, prep.checked.plant
    results = records_to_results(records, prep.spec)
    results.provenance, results.partial = provenance, partial
    results.plant_warnings, results.conformance = list(plant.warnings), plant.conformance
    view = build_view(results, requirements)
    return RecordReports(
        results,
        junit_xml(results, requirements, strict=opts.junit_strict, view=view),
        results_json_text(prep.out / "results.json", results, requirements, view=view),
    )


def mismatches(records: Mapping[int, Mapping[str, Any]], kept: Sequence[Landing]) -> list[int]:
    """Indices whose re-simulation disagrees with the sweep (metrics or verdicts; timings excluded)."""
    bad = []
    for landing in kept:
        if landing.record["metrics"] is None:
            continue
        swept = records[landing.index]
        metrics = {n: v for n, v in landing.record["metrics"].items() if n not in TIMING_FIELDS}
        expected = {n: v for n, v in (swept["metrics"] or {}).items() if n not in TIMING_FIELDS}
        if metrics != expected or landing.record["verdicts"] != swept["verdicts"]:
            bad.append(landing.index)
    return bad


def _kept_results(prep: Prepared, kept: Sequence[Landing]) -> list[ScenarioResult]:
    """The re-simulated landings as results, the plant parameters flown relabelled with the dispersions."""
    from ..cosim.flown import with_dispersion_sources

    dispersed = [d.field for d in prep.spec.dispersions]
    out = []
    for landing in kept:
        flown = landing.record.get("parameters_flown")
        flown = None if flown is None else with_dispersion_sources(flown, dispersed)
        out.append(scenario_result(landing.record, prep.spec.scenario_data(landing.index), landing.trace, flown))
    return out


def write_outputs(prep: Prepared, opts: Any, records: list[dict[str, Any]], summary: dict[str, Any], kept: Kept,
                  provenance: dict[str, Any]) -> tuple[RunResults, list]:  # fmt: skip
    """``report/`` (the re-simulated scenarios' verify report, through the reports' one entry, with the plots the
    workers drew), JUnit and results.json over every record (one view), and the figures (drawn here when the
    workers did not: after an interrupt); the results and the paths written. Times the reports into
    ``prep.timings_s`` (and the plots drawn here)."""
    from ..outdir import replacing, write_text
    from ..progress import stage_line
    from ..reports import write_reports

    out, requirements = prep.out, prep.checked.requirements
    figures = kept.figures
    if opts.plots and figures is None:
        figures = draw_figures(prep, None, records, summary, kept)
    start = time.perf_counter()
    written: list = []
    kept_plots_s = 0.0  # the report/ plots drawn while its reports were written: plots, not reports
    if kept.results is not None:
        report = prep.out / "report"
        stage_line(f"writing reports: report/ ({len(kept.landings)} re-simulated scenarios)")
        kept.results.provenance = provenance
        drawn = {sid: report / name for sid, name in prep.plot_names.items() if (report / name).is_file()}
        paths = write_reports(report, kept.results, requirements, plots=opts.plots, junit_strict=opts.junit_strict,
                              title=f"campaign {prep.spec.name}: failures and worst cases, re-simulated",
                              scenario_plots=drawn, requirement_plots=(figures or {}).get("overlay"),
                              view=kept.view).paths  # fmt: skip
        kept_plots_s = kept.results.timings_s.get("plots", 0.0)
        prep.timings_s["plots"] = prep.timings_s.get("plots", 0.0) + kept_plots_s
        written += [*paths.values(), *(report / p.format(x.scenario_id) for x in kept.landings
                                       for p in ARTEFACTS.values())]  # fmt: skip
    stage_line(f"writing reports: junit.xml and results.json ({len(records)} scenarios)")
    reports = kept.record_reports or record_reports(prep, opts, records, summary.get("partial_reason"), provenance)
    with replacing(out / "junit.xml") as tmp:
        tmp.write_bytes(reports.junit)
    written += [out / "junit.xml", write_text(out / "results.json", reports.json)]
    prep.timings_s["reports"] = time.perf_counter() - start - kept_plots_s
    summary["images"] = {} if not opts.plots else {kind: (figures or {}).get(kind, {}) for kind in KINDS}
    return reports.results, [*written, *(p for paths in summary["images"].values() for p in paths.values())]
