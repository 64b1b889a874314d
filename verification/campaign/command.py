"""``slopeland campaign``: a Monte Carlo campaign, swept on an executor, streamed to disk, summarised.

Stages (each a function below):

1. :func:`prepare` - spec, requirements, plant binding, controllers (bad input ends with exit code 2 before
   anything flies), the output store opened fresh or resumed;
2. :func:`sweep` - workers return metrics and verdicts only; each record is appended to ``results.jsonl`` as it
   arrives, so a killed campaign resumes with ``--resume``;
3. :func:`resimulate` - the failures and worst margins flown again by index, locally, with traces, plots and
   recordings (``report/``);
4. :func:`write_outputs` - summary (pass rates with Wilson 95 % intervals, margin histograms, worst scenarios
   with their replay commands), ``campaign.html``, ``summary.json`` and the JUnit / JSON outputs of
   ``slopeland verify`` over every scenario.

Exit code as ``slopeland verify``: 0 when every must requirement holds on every scenario (all of which
completed), 1 otherwise, 2 on bad input.

The output folder is owned by one campaign at a time (:func:`~slopeland.verification.outdir.owned_folder`).
SIGINT/SIGTERM stop the workers; what finished is already in ``results.jsonl``, the summary and reports are
written from it marked partial (``"partial": true``, no re-simulation) and the exit code is 130/143; ``--resume``
continues.
"""

from __future__ import annotations

import contextlib
import json
import shlex
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.verification.campaign.bundle import FileBundle
from slopeland.verification.campaign.spec import CampaignSpec, load_campaign, with_samples
from slopeland.verification.campaign.store import CampaignStore
from slopeland.verification.campaign.worker import SweepTask, errored_record, sweep_one
from slopeland.verification.executors import Executor, Interrupted, PebbleExecutor, make_executor, stop_on_signals
from slopeland.verification.monitors.requirements import BUILTIN, RequirementSources, as_sources, requirement_files
from slopeland.verification.monitors.results import RunResults, ScenarioResult
from slopeland.verification.pipeline import PlantCheck, Task, job_count
from slopeland.verification.reports.manifest import OutputFolder
from slopeland.verification.reports.model import safe_name
from slopeland.verification.reports.results_json import ARTEFACTS

__all__ = [
    "CampaignOptions",
    "RunInputs",
    "campaign_command",
    "plant_words",
    "records_to_results",
    "replay_command",
    "requirements_sha",
    "run_sweep",
    "sweep_scenarios",
    "worker_counts",
]

TIMING_FIELDS = ("wall_s",)
"""Metrics that measure the machine, not the landing (excluded when runs are compared)."""


@dataclass(frozen=True)
class CampaignOptions:
    """What ``slopeland campaign`` was asked to do (the CLI's flags, typed); None = not given."""

    spec: str
    out: Path | None = None
    jobs: int = 0
    scheduler: str | None = None
    dask_local: int | None = None
    serial: bool = False
    resume: bool = False
    retry_errors: bool = False
    samples: int | None = None
    timeout_s: float | None = None
    requirements: tuple[Path | str, ...] = ()
    plant: Path | None = None
    map_path: Path | None = None
    fmi: int = 3
    plots: bool = True
    recordings: bool = True
    junit_strict: bool = False
    overwrite: bool = False


@dataclass(frozen=True)
class RunInputs:
    """The files every landing of a campaign needs: plant FMU, optional mapping, requirement sources."""

    fmu_path: Path
    map_path: Path | None
    requirements: RequirementSources

    @property
    def map_str(self) -> str | None:
        return str(self.map_path) if self.map_path else None


def replay_command(spec_path: str | Path, index: int, plant: Path | None = None, mapping: Path | None = None,
                   fmi: int = 3) -> str:  # fmt: skip
    """The command that flies scenario ``index`` of the campaign again, alone."""
    words = ["slopeland", "run", "--campaign", str(Path(spec_path).resolve()), "--index", str(index)]
    return shlex.join(words + plant_words(plant, mapping, fmi))


def plant_words(plant: Path | None, mapping: Path | None, fmi: int) -> list[str]:
    """The ``--plant`` / ``--fmi`` and ``--map`` words of a replay command (absolute paths)."""
    words = ["--plant", str(Path(plant).resolve())] if plant is not None else ["--fmi", str(fmi)] if fmi != 3 else []
    return words + (["--map", str(Path(mapping).resolve())] if mapping is not None else [])


def worker_counts(opts: Any, landings: int) -> dict[str, int | None]:
    """``jobs`` and ``dask_local`` of :func:`~slopeland.verification.executors.make_executor` for ``landings``:
    each capped at the landings and the maximum (:func:`~slopeland.verification.pipeline.job_count`)."""
    dask_local = job_count(opts.dask_local, landings, "--dask-local") if opts.dask_local else None
    return {"jobs": job_count(opts.jobs, landings), "dask_local": dask_local}


def run_sweep(spec: CampaignSpec, executor: Executor, indices: Iterable[int], inputs: RunInputs,
              on_record: Callable[[dict[str, Any]], None], *, ship_files: bool = False) -> None:  # fmt: skip
    """Fly ``indices`` of ``spec`` on ``executor``; call ``on_record`` with each record as it completes.

    ``ship_files``: send the FMU, mapping and requirement files with the tasks (workers on other machines).
    """

    def with_values(record: dict[str, Any]) -> None:
        record["values"] = spec.values(record["index"])
        on_record(record)

    scenarios = ((k, spec.scenario_data(k)) for k in indices)
    sweep_scenarios(executor, scenarios, inputs, with_values, ship_files=ship_files)


def sweep_scenarios(executor: Executor, scenarios: Iterable[tuple[int, dict[str, Any]]], inputs: RunInputs,
                    on_record: Callable[[dict[str, Any]], None], *, ship_files: bool = False) -> None:  # fmt: skip
    """Fly ``(index, scenario data)`` items on ``executor`` with :func:`sweep_one`; call ``on_record`` with each
    record as it completes (in completion order; an item that did not return becomes an errored record)."""
    files = FileBundle.collect(inputs.fmu_path, inputs.map_path, inputs.requirements) if ship_files else None
    fmu = str(inputs.fmu_path)
    ids: dict[int, str] = {}

    def tasks() -> Iterator[tuple[int, SweepTask]]:
        for k, data in scenarios:
            ids[k] = str(data.get("id", k))
            yield k, SweepTask(k, data, fmu, inputs.map_str, inputs.requirements, files)

    for outcome in executor.run(sweep_one, tasks()):
        k = outcome.index
        if outcome.error is None:
            record = outcome.value
        else:
            record = errored_record(k, ids[k], outcome.error, retry=outcome.retry)
        del ids[k]
        on_record(record)


def records_to_results(records: Iterable[Mapping[str, Any]], spec: CampaignSpec) -> RunResults:
    """Records as verify's :class:`RunResults` (metrics and verdicts, no trace columns) for JUnit/JSON."""
    from slopeland.verification.cosim.flown import with_dispersion_sources
    from slopeland.verification.cosim.trace import Trace
    from slopeland.verification.monitors.verdict import Verdict

    out = []
    dispersed = [d.field for d in spec.dispersions]
    for r in records:
        data = spec.scenario_data(r["index"])
        if r.get("parameters_flown") is not None:  # (records of an older slopeland have none)
            data["plant_parameters_flown"] = with_dispersion_sources(r["parameters_flown"], dispersed)
        trace = None
        if r["metrics"] is not None:
            trace = Trace({"t": np.empty(0)}, dict(r["events"] or {}), dict(r["metrics"]), data)
        verdicts = [Verdict(**v) for v in r["verdicts"]]
        out.append(ScenarioResult(r["id"], data, trace, verdicts, error=r["error"]))
    return RunResults(out, kind="campaign")


# ------------------------------------------------------------------------------------------------ 1. prepare
@dataclass
class Prepared:
    """A campaign ready to sweep: the spec, its requirements and inputs, the opened store and the work left."""

    spec: CampaignSpec
    requirements: list
    inputs: RunInputs
    out: Path
    timeout_s: float
    store: CampaignStore
    manifest: dict[str, Any]
    done: dict[int, dict[str, Any]]
    folder: OutputFolder
    """What slopeland wrote into ``out`` (the manifest; nothing else there is touched)."""
    owner: contextlib.ExitStack = field(default_factory=contextlib.ExitStack)
    """Holds the output folder's lock (:func:`~slopeland.verification.outdir.owned_folder`) until closed."""
    kept: list[int] = field(default_factory=list)
    """The indices re-simulated into ``report/``."""
    plot_names: dict[str, str] = field(default_factory=dict)
    """The re-simulated scenarios' plot paths in ``report/`` by scenario id (``plots/<key>_<id>.png``)."""
    plant: PlantCheck = field(default_factory=lambda: PlantCheck((), {}))
    """What the preflight found about the plant (warnings and conformance every report carries)."""

    @property
    def todo(self) -> list[int]:
        return [k for k in range(self.spec.total) if k not in self.done]


def requirements_sha(sources: RequirementSources) -> str:
    """SHA-256 of every requirement file by file name, in load order (where the files live does not matter)."""
    from slopeland.verification.cosim.archive import sha256_file

    hashes: dict[str, str] = {}
    for f in requirement_files(sources):
        name = f.name if f.name not in hashes else f"{f.name}#{len(hashes)}"
        hashes[name] = sha256_file(f)
    return json.dumps(hashes)


def _preflight(spec: CampaignSpec, requirements: list, inputs: RunInputs, timeout_s: float) -> PlantCheck:
    from slopeland.errors import ConfigError
    from slopeland.verification.pipeline import check_pairs, preflight

    scenarios = []
    for k in range(min(spec.total, 64)):  # enough draws to meet every controller of a choice dispersion
        try:
            scenarios.append(spec.scenario(k))
        except ConfigError:
            continue  # an invalid draw is that scenario's error, recorded in the sweep
    if not scenarios:
        spec.scenario(0)  # raises with the reason
    plant = preflight(scenarios, requirements, inputs.fmu_path, inputs.map_path, timeout_s=timeout_s)
    check_pairs(requirements, scenarios, inputs.requirements)
    return plant


def _manifest(spec: CampaignSpec, inputs: RunInputs) -> dict[str, Any]:
    """What the campaign in the folder is (a resume must match it)."""
    from slopeland.verification.cosim.archive import sha256_file

    return {
        "name": spec.name,
        "spec_path": str(Path(spec.source).resolve()),
        "spec_identity": spec.identity(),
        "seed": spec.seed,
        "samples": spec.samples,
        "total": spec.total,
        "fmu_path": str(inputs.fmu_path),
        "fmu_sha256": sha256_file(inputs.fmu_path),
        "map_sha256": sha256_file(inputs.map_path) if inputs.map_path else None,
        "requirements_sha256": requirements_sha(inputs.requirements),
    }


def _shown(indices: list[int]) -> str:
    return ", ".join(map(str, indices[:5])) + (", ..." if len(indices) > 5 else "")


def _report_repairs(store: CampaignStore) -> None:
    """One line each for duplicated indices found and scenarios a resume runs again."""
    if store.duplicates:
        print(f"note: {store.results_path}: {len(store.duplicates)} indices appeared more than once "
              f"({_shown(store.duplicates)}); kept one record of each", file=sys.stderr)  # fmt: skip
    if store.retried:
        print(f"note: running {len(store.retried)} recorded scenarios again ({_shown(store.retried)})",
              file=sys.stderr)  # fmt: skip


def prepare(opts: CampaignOptions, fmu_path: Path, command: str = "slopeland campaign") -> Prepared:
    """Load and check everything, own the output folder, open the store (fresh or resumed); raises
    SlopelandError on bad input (also when another run holds the folder). Close ``owner`` when done."""
    from slopeland.verification.monitors.requirements import load_requirements
    from slopeland.verification.reports.manifest import owned_output

    spec = load_campaign(opts.spec)
    if opts.samples is not None:
        spec = with_samples(spec, opts.samples)
    inputs = RunInputs(fmu_path, opts.map_path, as_sources(opts.requirements or spec.requirements or BUILTIN))
    requirements = load_requirements(inputs.requirements)
    timeout_s = opts.timeout_s if opts.timeout_s is not None else spec.time_limit_s
    plant = _preflight(spec, requirements, inputs, timeout_s)
    owner = contextlib.ExitStack()
    try:
        folder = owner.enter_context(owned_output(opts.out or Path("out/campaign") / spec.name, command,
                                                  overwrite=opts.overwrite))  # fmt: skip
        store = CampaignStore(folder.root)
        if opts.resume and store.holds_own_manifest():
            folder.adopt(store.files)
        folder.claim([*store.files, *campaign_files(requirements, spec, opts)])
        manifest = _manifest(spec, inputs)
        done = store.open(manifest, resume=opts.resume, retry_errors=opts.retry_errors)
    except BaseException:
        owner.close()
        raise
    _report_repairs(store)
    return Prepared(
        spec, requirements, inputs, folder.root, timeout_s, store, manifest, done, folder, owner, plant=plant
    )


CAMPAIGN_FILES = ("summary.json", "campaign.html", "junit.xml", "results.json")
"""The files of a campaign's folder beside its store, histograms, sensitivity plots and ``report/``."""
REPORT_FILES = ("report/report.html", "report/results.json", "report/junit.xml")
"""The re-simulated scenarios' reports (when the spec keeps any)."""


def campaign_files(requirements: Iterable[Any], spec: CampaignSpec, opts: CampaignOptions) -> list[str]:
    """Every file the campaign writes whose name is known before it flies (the kept scenarios' are not)."""
    images = [f"{kind}/{safe_name(r.id)}.png" for r in requirements for kind in ("histograms", "sensitivity")]
    kept = REPORT_FILES if spec.keep_worst or spec.keep_failures else ()
    return [*CAMPAIGN_FILES, *kept, *(images if opts.plots else [])]


# ------------------------------------------------------------------------------------------------ 2. sweep
def sweep(prep: Prepared, executor: Executor, *, ship_files: bool) -> tuple[float, Interrupted | None]:
    """Fly every scenario not yet done, streaming records to the store; return the sweep's wall time [s] and the
    interrupt that stopped it early (None when it ran to the end)."""
    from slopeland.verification.progress import Progress, verdict_flags

    todo = prep.todo
    stale = sorted(k for k in prep.done if k >= prep.spec.total)
    print(f"campaign {prep.spec.name}: {prep.spec.total} scenarios, {len(prep.done) - len(stale)} already done, "
          f"{len(todo)} to run")  # fmt: skip
    if not executor.crash_safe:
        print(f"note: the {executor.name} executor is not crash-safe and has no time limit", file=sys.stderr)
    start = time.perf_counter()
    progress = Progress(len(todo), label="landings")

    def on_record(record: dict[str, Any]) -> None:
        prep.store.append(record)
        failed = (v["severity"] for v in record["verdicts"] if not v["passed"])
        progress.update(verdict_flags(failed, record["error"] is not None))

    interrupted = None
    try:
        with executor:
            run_sweep(prep.spec, executor, todo, prep.inputs, on_record, ship_files=ship_files)
    except Interrupted as exc:
        interrupted = exc
    finally:
        progress.close()
        prep.store.close()
    return time.perf_counter() - start, interrupted


# ------------------------------------------------------------------------------------------------ 3. re-simulate
def resimulate(prep: Prepared, indices: list[int], recordings: bool, jobs: int, *,
               plots: bool = False) -> list[ScenarioResult]:  # fmt: skip
    """Fly the kept scenarios again, locally, writing traces, recordings and (``plots``) each scenario's plot;
    crashes are contained as in the sweep."""
    from slopeland.verification.pipeline import run_tasks
    from slopeland.verification.reports.model import plot_name, scenario_keys

    spec, inputs = prep.spec, prep.inputs
    prep.kept = list(indices)
    keys = scenario_keys([spec.scenario_id(k) for k in indices])
    prep.plot_names = {sid: plot_name(key, sid) for sid, key in keys.items()}
    prep.folder.clear("report/")  # the previous report (only what slopeland wrote): no mix of two runs
    if not indices:
        return []
    ids = [spec.scenario_id(k) for k in indices]
    prep.folder.claim([*(f"report/{p}" for p in prep.plot_names.values()),
                       *(f"report/{pattern.format(sid)}" for sid in ids for pattern in ARTEFACTS.values()),
                       *(f"report/plots/requirement_{safe_name(r.id)}.png" for r in prep.requirements)])  # fmt: skip
    report = str(prep.out / "report")
    tasks = [Task(spec.scenario_data(k), f"{spec.source} [scenario {k}]", str(inputs.fmu_path), inputs.map_str,
                  inputs.requirements, report, recordings, (),
                  prep.plot_names[spec.scenario_id(k)] if plots else None) for k in indices]  # fmt: skip
    with PebbleExecutor(min(jobs, len(tasks)), prep.timeout_s) as pool:
        return run_tasks(tasks, pool)


def _mismatches(records: Mapping[int, Mapping[str, Any]], kept: list[ScenarioResult], indices: list[int]) -> list[int]:
    """Indices whose re-simulation disagrees with the sweep (metrics or verdicts; timings excluded)."""
    from slopeland.verification.jsondata import plain

    bad = []
    for k, result in zip(indices, kept, strict=True):
        if result.trace is None:
            continue
        sweep_record = records[k]
        metrics = {n: v for n, v in plain(result.trace.metrics).items() if n not in TIMING_FIELDS}
        expected = {n: v for n, v in (sweep_record["metrics"] or {}).items() if n not in TIMING_FIELDS}
        if metrics != expected or [plain(v.to_dict()) for v in result.verdicts] != sweep_record["verdicts"]:
            bad.append(k)
    return bad


# ------------------------------------------------------------------------------------------------ 4. outputs
def write_outputs(prep: Prepared, opts: CampaignOptions, swept: Swept, provenance: dict[str, Any]) -> RunResults:
    """The re-simulated report, JUnit, results.json and the histograms over every record."""
    from slopeland.verification.campaign.report import write_histograms, write_sensitivity
    from slopeland.verification.reports.junit import write_junit
    from slopeland.verification.reports.results_json import write_results_json

    out, records, summary = prep.out, swept.records, swept.summary
    if swept.kept:
        _write_kept_report(prep, opts, swept.kept, provenance)
    results = records_to_results(records, prep.spec)
    results.provenance = provenance
    results.partial = summary.get("partial_reason")
    results.plant_warnings, results.conformance = list(prep.plant.warnings), prep.plant.conformance
    write_junit(out / "junit.xml", results, prep.requirements, strict=opts.junit_strict)
    write_results_json(out / "results.json", results, prep.requirements)
    summary["images"] = {} if not opts.plots else {
        "histogram": write_histograms(out / "histograms", records, summary),
        "sensitivity": write_sensitivity(out / "sensitivity", records, summary),
    }  # fmt: skip
    images = [path for paths in summary["images"].values() for path in paths.values()]
    prep.folder.record([*prep.store.files, out / "junit.xml", out / "results.json", *images])
    return results


def _write_kept_report(prep: Prepared, opts: CampaignOptions, kept: list[ScenarioResult],
                       provenance: dict[str, Any]) -> None:  # fmt: skip
    """``report/``: the re-simulated scenarios' verify report (the folder's previous report removed first)."""
    from slopeland.verification.cosim.flown import with_dispersion_sources
    from slopeland.verification.reports import write_reports

    report = prep.out / "report"
    replay = {r.scenario_id: replay_command(prep.spec.source, k, opts.plant, opts.map_path, opts.fmi)
              for k, r in zip(prep.kept, kept, strict=True)}  # fmt: skip
    dispersed = [d.field for d in prep.spec.dispersions]
    for result in kept:
        flown = result.scenario.get("plant_parameters_flown")
        if flown is not None:
            result.scenario = {**result.scenario, "plant_parameters_flown": with_dispersion_sources(flown, dispersed)}
    results = RunResults(kept, provenance=provenance, replay=replay, kind="campaign",
                         plant_warnings=list(prep.plant.warnings), conformance=prep.plant.conformance)  # fmt: skip
    drawn = {sid: report / name for sid, name in prep.plot_names.items() if (report / name).is_file()}
    paths = write_reports(report, results, prep.requirements, plots=opts.plots, junit_strict=opts.junit_strict,
                          title=f"campaign {prep.spec.name}: failures and worst cases, re-simulated",
                          scenario_plots=drawn)  # fmt: skip
    artefacts = [report / pattern.format(r.scenario_id) for r in kept for pattern in ARTEFACTS.values()]
    prep.folder.record([*paths.values(), *artefacts])


def _records(prep: Prepared) -> list[dict[str, Any]]:
    by_index = {k: r for k, r in prep.store.records().items() if k < prep.spec.total}
    return [by_index[k] for k in sorted(by_index)]


def campaign_command(opts: CampaignOptions, fmu_path: Path, argv: list[str]) -> int:
    """Run (or resume) a campaign and write every output; return the exit code."""
    wall0 = time.perf_counter()
    with stop_on_signals():
        prep = prepare(opts, fmu_path, shlex.join(argv))
        with prep.owner:
            return _run(prep, opts, argv, wall0)


@dataclass
class Swept:
    """What the sweep and the re-simulation produced."""

    records: list[dict[str, Any]]
    """Every record of the campaign, by index (as in ``results.jsonl``)."""
    summary: dict[str, Any]
    kept: list[ScenarioResult]
    timings_s: dict[str, float]
    executor: dict[str, Any]
    """The executor's name and number of workers."""
    interrupted: Interrupted | None
    """The interrupt that stopped the campaign early, or None."""


def _sweep_and_resimulate(prep: Prepared, opts: CampaignOptions) -> Swept:
    """Sweep, summarise the records, re-simulate the kept ones (skipped after an interrupt)."""
    from slopeland.verification.campaign.summary import select_kept, summarize_records

    executor = make_executor(**worker_counts(opts, len(prep.todo)), scheduler=opts.scheduler, serial=opts.serial,
                             timeout_s=prep.timeout_s)  # fmt: skip
    with executor:  # closed whatever happens (sweep closes it too, once it is done)
        # a remote scheduler's workers do not see this machine's files: the inputs travel with the tasks
        sweep_s, interrupted = sweep(prep, executor, ship_files=bool(opts.scheduler))
    records = _records(prep)
    summary = summarize_records(records, prep.requirements,
                                lambda k: replay_command(prep.spec.source, k, opts.plant, opts.map_path, opts.fmi),
                                worst_n=max(prep.spec.keep_worst, 5))  # fmt: skip
    kept_idx = [] if interrupted else select_kept(records, prep.spec.keep_worst, prep.spec.keep_failures)
    resim0 = time.perf_counter()
    try:
        kept = resimulate(prep, kept_idx, prep.spec.recordings and opts.recordings, job_count(opts.jobs, len(kept_idx)),
                          plots=opts.plots)  # fmt: skip
    except Interrupted as exc:
        kept, kept_idx, interrupted = [], [], exc
    summary["resimulated"] = kept_idx
    summary["resimulation_mismatches"] = _mismatches({r["index"]: r for r in records}, kept, kept_idx)
    summary["partial"] = interrupted is not None
    summary["partial_reason"] = None if interrupted is None else (
        f"interrupted by {interrupted.signal_name} with {len(records)} of {prep.spec.total} scenarios done; "
        "continue with --resume")  # fmt: skip
    timings_s = {"sweep": sweep_s, "resimulation": time.perf_counter() - resim0}
    return Swept(records, summary, kept, timings_s, {"name": executor.name, "workers": executor.workers}, interrupted)


def _run(prep: Prepared, opts: CampaignOptions, argv: list[str], wall0: float) -> int:
    from slopeland.verification.reports.model import exit_code
    from slopeland.verification.reports.results_json import collect_provenance

    flown = len(prep.todo)
    swept = _sweep_and_resimulate(prep, opts)
    summary, timings_s = swept.summary, swept.timings_s
    provenance = collect_provenance(argv, prep.inputs.fmu_path, seeds={"campaign": prep.spec.seed})
    results = write_outputs(prep, opts, swept, provenance)
    results.timings_s.update(timings_s)
    timings_s["total"] = time.perf_counter() - wall0
    report_link = "report/report.html" if swept.kept else None
    _write_summary(prep, swept.executor, summary, provenance, timings_s, flown, report_link=report_link)
    print(_summary_text(summary, timings_s["sweep"], flown, swept.executor))
    print(f"outputs: {prep.out}/campaign.html, summary.json, junit.xml, results.json, results.jsonl"
          + (f"; failures and worst cases in {prep.out}/report/" if swept.kept else ""))  # fmt: skip
    if swept.interrupted is not None:
        print(f"PARTIAL: {summary['partial_reason']}")
        return swept.interrupted.exit_code
    return exit_code(results)


def _write_summary(prep: Prepared, executor: Mapping[str, Any], summary: dict[str, Any], provenance: dict[str, Any],
                   timings_s: dict[str, float], flown: int, *, report_link: str | None) -> None:  # fmt: skip
    """``campaign.html`` and ``summary.json``; ``executor``: its name and number of workers."""
    from slopeland.verification.campaign.report import write_campaign_html
    from slopeland.verification.jsondata import dumps
    from slopeland.verification.outdir import write_text

    images = summary.pop("images")
    meta = {"name": prep.spec.name, "description": prep.spec.description, "executor": executor["name"],
            "workers": executor["workers"], "partial": summary.get("partial_reason")}  # fmt: skip
    write_campaign_html(prep.out / "campaign.html", summary, meta, images, report_link)
    sweep_s = timings_s["sweep"]
    doc = {
        "campaign": prep.manifest,
        "executor": {**executor, "time_limit_s": prep.timeout_s},
        "timings_s": timings_s,
        "throughput_landings_per_s": flown / sweep_s if sweep_s > 0 and flown else None,
        "plant_warnings": list(prep.plant.warnings),
        **summary,
        "provenance": provenance,
    }
    write_text(prep.out / "summary.json", dumps(doc, indent=2) + "\n")
    prep.folder.record(["campaign.html", "summary.json"])


def _summary_text(summary: Mapping[str, Any], sweep_s: float, flown: int, executor: Mapping[str, Any]) -> str:
    rate = f"{flown / sweep_s:.1f} landings/s" if sweep_s > 0 and flown else "nothing to fly"
    lines = [
        f"\n{summary['scenarios']} scenarios ({summary['completed']} completed, {summary['errored']} errored); "
        f"sweep {sweep_s:.1f} s on {executor['workers']} {executor['name']} worker(s), {rate}",
        f"{'requirement':<14} {'sev':<6} {'passed':>11} {'rate':>7}  {'Wilson 95 %':<17} {'n/e':>5}  "
        "worst (index, margin)",
    ]
    for row in summary["requirements"]:
        lo, hi = row["wilson95"]
        rate_s = "n/a" if row["pass_rate"] is None else f"{100 * row['pass_rate']:.1f}%"
        worst = row["worst"][0] if row["worst"] else None
        worst_s = "" if worst is None else f"#{worst['index']} {_margin_text(worst['margin'], row['unit'])}"
        lines.append(
            f"{row['id']:<14} {row['severity']:<6} {row['passed']:>5}/{row['scenarios']:<5} {rate_s:>7}  "
            f"[{100 * lo:5.1f}, {100 * hi:5.1f}] %  {row['not_evaluable']:>5}  {worst_s}"
        )
    for name, group in summary.get("groups", {}).items():
        lo, hi = group["wilson95"]
        lines.append(f"jointly, all of {name}: {group['passed']}/{group['scenarios']} "
                     f"({100 * group['pass_rate']:.1f} %, Wilson 95 % [{100 * lo:.1f}, {100 * hi:.1f}] %; "
                     "errored and not evaluable count as failures)")  # fmt: skip
    lines.append("n/e = failed, not evaluable (no margin: e.g. no touchdown); worst = docs/campaigns.md's order")
    if summary["errors"]:
        lines.append("errored: " + ", ".join(f"{k} {n}" for k, n in summary["error_kinds"].items()))
        first = summary["errors"][0]
        lines.append(f"  e.g. #{first['index']}: {first['error'][:160]}")
    if summary.get("resimulation_mismatches"):
        lines.append(f"WARNING: re-simulation differs from the sweep for {summary['resimulation_mismatches']}")
    worst_case = _worst_case(summary)
    if worst_case is not None:
        row, w = worst_case
        lines.append(f"replay the worst case ({row['id']}, {row['severity']}, {_margin_text(w['margin'], row['unit'])}"
                     f"): {w['replay']}")  # fmt: skip
    return "\n".join(lines)


def _margin_text(margin: float | None, unit: str) -> str:
    return "not evaluable" if margin is None else f"{margin:+.4g} {unit}".rstrip()


def _worst_case(summary: Mapping[str, Any]) -> tuple[Mapping[str, Any], Mapping[str, Any]] | None:
    """The worst failing case of a must requirement (else of any requirement, else the worst margin overall)."""
    from slopeland.verification.monitors.ranking import worst_first_key

    candidates = [(row, row["worst"][0]) for row in summary["requirements"] if row["worst"]]
    for pool in ([c for c in candidates if c[0]["severity"] == "must" and not c[1]["passed"]],
                 [c for c in candidates if not c[1]["passed"]], candidates):  # fmt: skip
        if pool:
            return min(pool, key=lambda c: worst_first_key(c[1]["margin"], c[1].get("end_s"), c[1]["index"]))
    return None
