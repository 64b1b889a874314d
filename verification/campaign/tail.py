"""Stages 3 and 4 of ``slopeland campaign``: the kept landings re-simulated with traces, plots and recordings
(``report/``), then every output written from the records (the kept report, JUnit and results.json over every
scenario, histograms, sensitivity plots), each stage on the progress line and timed."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from slopeland.verification.campaign.prepare import Prepared
from slopeland.verification.campaign.sweep import records_to_results
from slopeland.verification.engine import TIMING_FIELDS, Keep, Landing, Plan, fly, scenario_result
from slopeland.verification.engine.replay import campaign_replay
from slopeland.verification.executors import Executor, pause_at
from slopeland.verification.monitors.results import RunResults, ScenarioResult
from slopeland.verification.reports.model import safe_name
from slopeland.verification.reports.results_json import ARTEFACTS

__all__ = ["mismatches", "resimulate", "write_outputs"]


def resimulate(prep: Prepared, executor: Executor, indices: list[int], *, recordings: bool,
               plots: bool) -> list[Landing]:  # fmt: skip
    """Fly the kept scenarios again into ``report/`` (the previous report removed first) with traces, recordings
    and (``plots``) each scenario's plot drawn by the workers; the landings in index order."""
    from slopeland.verification.progress import Progress, verdict_flags
    from slopeland.verification.reports.model import plot_name, scenario_keys

    spec = prep.spec
    start = time.perf_counter()
    prep.kept = list(indices)
    prep.folder.clear("report/")  # the previous report (only what slopeland wrote): no mix of two runs
    if not indices:
        return []
    ids = [spec.scenario_id(k) for k in indices]
    prep.plot_names = names = {sid: plot_name(key, sid) for sid, key in scenario_keys(ids).items()}
    requirement_plots = [f"report/plots/requirement_{safe_name(r.id)}.png" for r in prep.checked.requirements]
    prep.folder.claim([*(f"report/{p}" for p in names.values()), *requirement_plots,
                       *(f"report/{kind.format(sid)}" for sid in ids for kind in ARTEFACTS.values())])  # fmt: skip
    keep = Keep(trace=True, folder=str(prep.out / "report"), recordings=recordings, plots=names if plots else {})
    progress = Progress(len(indices), label="landings re-simulated")

    def on_landing(landing: Landing) -> None:
        progress.update(verdict_flags(landing.failed_severities, landing.error is not None), landing.scenario_id)
        pause_at("tail")

    try:
        landings = fly(Plan([(k, spec.scenario(k)) for k in indices], prep.checked.inputs, keep), executor, on_landing)
    finally:
        progress.close()
        prep.timings_s["resimulation"] = time.perf_counter() - start
    return sorted(landings, key=lambda landing: landing.index)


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
    from slopeland.verification.cosim.flown import with_dispersion_sources

    dispersed = [d.field for d in prep.spec.dispersions]
    out = []
    for landing in kept:
        flown = landing.record.get("parameters_flown")
        flown = None if flown is None else with_dispersion_sources(flown, dispersed)
        out.append(scenario_result(landing.record, prep.spec.scenario_data(landing.index), landing.trace, flown))
    return out


def write_outputs(prep: Prepared, opts: Any, records: list[dict[str, Any]], summary: dict[str, Any],
                  kept: Sequence[Landing], provenance: dict[str, Any]) -> tuple[RunResults, list]:  # fmt: skip
    """``report/`` (the re-simulated scenarios' verify report, through the reports' one entry), JUnit and
    results.json over every record (one view), the histograms and sensitivity plots; the results and the paths
    written. Times the plots and the reports into ``prep.timings_s``."""
    from slopeland.verification.campaign.report import write_histograms, write_sensitivity
    from slopeland.verification.reports import write_reports
    from slopeland.verification.reports.junit import write_junit
    from slopeland.verification.reports.model import build_view
    from slopeland.verification.reports.results_json import write_results_json

    out, requirements, plant = prep.out, prep.checked.requirements, prep.checked.plant
    start = time.perf_counter()
    written: list = []
    kept_plots_s = 0.0
    if kept:
        report = prep.out / "report"
        results = RunResults(_kept_results(prep, kept), provenance=provenance, kind="campaign",
                             replay={x.scenario_id: campaign_replay(prep.spec.source, x.index, prep.checked.inputs)
                                     for x in kept}, plant_warnings=list(plant.warnings),
                             conformance=plant.conformance)  # fmt: skip
        drawn = {sid: report / name for sid, name in prep.plot_names.items() if (report / name).is_file()}
        paths = write_reports(report, results, requirements, plots=opts.plots, junit_strict=opts.junit_strict,
                              title=f"campaign {prep.spec.name}: failures and worst cases, re-simulated",
                              scenario_plots=drawn).paths  # fmt: skip
        kept_plots_s = results.timings_s.get("plots", 0.0)
        written += [*paths.values(), *(report / p.format(x.scenario_id) for x in kept for p in ARTEFACTS.values())]
    results = records_to_results(records, prep.spec)
    results.provenance, results.partial = provenance, summary.get("partial_reason")
    results.plant_warnings, results.conformance = list(plant.warnings), plant.conformance
    view = build_view(results, requirements)
    written += [write_junit(out / "junit.xml", results, requirements, strict=opts.junit_strict, view=view),
                write_results_json(out / "results.json", results, requirements, view=view)]  # fmt: skip
    prep.timings_s["reports"] = time.perf_counter() - start - kept_plots_s
    start = time.perf_counter()
    summary["images"] = {} if not opts.plots else {
        "histogram": write_histograms(out / "histograms", records, summary),
        "sensitivity": write_sensitivity(out / "sensitivity", records, summary),
    }  # fmt: skip
    prep.timings_s["plots"] = kept_plots_s + time.perf_counter() - start
    return results, [*written, *(p for paths in summary["images"].values() for p in paths.values())]
