"""``slopeland campaign``: a Monte Carlo campaign, flown on the engine, streamed to disk, summarised.

Stages: options -> :func:`~.prepare.check_inputs` (spec, requirements, plant binding, controllers; bad input is
exit 2 before anything flies) -> the owned folder and its store, fresh or resumed (:func:`~.prepare.open_store`)
-> :func:`~.sweep.sweep` (records only, each appended to ``results.jsonl`` as it arrives) -> the kept landings
re-simulated with traces, plots and recordings on the same workers (:func:`~.tail.resimulate`) -> every figure
(histograms, sensitivity plots, the failed requirements' overlays) drawn on the same workers in parallel
(:func:`~.tail.draw_figures`) -> every output from the records (:func:`~.tail.write_outputs`,
:func:`~.finish.write_summary`: pass rates with Wilson 95 % intervals, worst scenarios with their replay commands,
``campaign.html``, ``summary.json``, and the JUnit / JSON outputs of ``slopeland verify`` over every scenario).

Exit code as ``slopeland verify``: 0 when every must requirement holds on every scenario (all of which
completed), 1 otherwise, 2 on bad input. SIGINT/SIGTERM at any instant after the folder is owned stop the
workers; what finished is already in ``results.jsonl``, the summary and reports are written from it marked
partial (``"partial": true``, no re-simulation), the exit code is 130/143, and ``--resume`` continues.
"""

from __future__ import annotations

import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..engine import executor_for, owned_run
from ..executors import Executor, Interrupted, pause_at
from ..options import JUnitOptions, SpecOptions, Where
from ..reports.manifest import OutputFolder
from .prepare import Checked, Prepared, check_inputs, open_store
from .tail import Kept

__all__ = ["CampaignOptions", "campaign_command"]


@dataclass(frozen=True, kw_only=True)
class CampaignOptions(SpecOptions, JUnitOptions):
    """What ``slopeland campaign`` was asked to do beyond the shared options (the CLI's flags, typed)."""

    retry_errors: bool = False
    samples: int | None = None


@dataclass
class _Campaign:
    """One campaign run: its options and checked inputs, and what it has done so far (the partial outputs read
    it after an interrupt)."""

    opts: CampaignOptions
    checked: Checked
    argv: list[str]
    wall0: float
    prep: Prepared | None = None
    executor: dict[str, Any] = field(default_factory=lambda: {"name": "processes", "workers": 0})
    kept: Kept = field(default_factory=Kept)
    summary: dict[str, Any] | None = None
    records: list[dict[str, Any]] | None = None
    """Every record of the finished sweep, read from the store once by the tail (None: not read yet)."""
    provenance: dict[str, Any] | None = None
    flown: int = 0


def campaign_command(opts: CampaignOptions, fmu_path: Path, argv: list[str]) -> int:
    """Run (or resume) a campaign and write every output; return the exit code."""
    wall0 = time.perf_counter()
    run = _Campaign(opts, check_inputs(opts, fmu_path), argv, wall0)
    out = opts.out or Path("out/campaign") / run.checked.spec.name
    return owned_run(out, shlex.join(argv), lambda folder: _fly(run, folder),
                     lambda folder, exc: _finish(run, folder, exc), overwrite=opts.overwrite)  # fmt: skip


def _fly(run: _Campaign, folder: OutputFolder) -> int:
    """Open the store, sweep, then the tail (re-simulation and figures) on the sweep's workers when they are local
    (a cluster's may not see this machine's files: local processes then)."""
    from .sweep import sweep

    prep = run.prep = open_store(run.checked, run.opts, folder)
    pause_at("planned")
    where = run.opts.where
    run.flown = len(prep.todo)
    # as many workers as the sweep or the tail can keep busy (a resumed campaign with none left: the tail's items)
    with executor_for(
        where, max(len(prep.todo), _tail_items(run)), run.checked.timeout_s, plots=run.opts.plots
    ) as executor:
        run.executor = {"name": executor.name, "workers": executor.workers}
        # a remote scheduler's workers do not see this machine's files: the inputs travel with the tasks
        sweep(prep, executor, ship_files=bool(where.scheduler))
        local = executor.name in ("processes", "serial")  # the same workers, warm
        if local:
            _tail(run, executor)
    if not local:
        with executor_for(
            Where(jobs=where.jobs), _tail_items(run), run.checked.timeout_s, plots=run.opts.plots
        ) as processes:
            _tail(run, processes)
    return _finish(run, folder, None)


def _tail_items(run: _Campaign) -> int:
    """The most items the tail gives the workers: the kept landings (at most every scenario) and, with plots, three
    figures per requirement (so a resumed campaign with nothing left to fly still draws on every core)."""
    spec, requirements = run.checked.spec, run.checked.requirements
    kept = min(spec.total, spec.keep_failures + spec.keep_worst * len(requirements))
    return kept + (3 * len(requirements) if run.opts.plots else 0)


def _tail(run: _Campaign, executor: Executor) -> None:
    """The kept landings re-simulated (the longest first) and every figure drawn, on ``executor``'s workers."""
    from .summary import select_kept
    from .tail import beside, draw_figures, kept_report, record_reports, resimulate

    prep, spec = run.prep, run.checked.spec
    records = run.records = _records(prep)
    kept = select_kept(records, spec.keep_worst, spec.keep_failures)
    steps = {r["index"]: (r["metrics"] or {}).get("steps", 0) for r in records}
    landings = resimulate(prep, executor, kept, recordings=spec.recordings and run.opts.recordings,
                          plots=run.opts.plots, steps=steps)  # fmt: skip
    run.kept = kept_report(prep, landings)
    run.summary = _summary(run, records)
    if run.opts.plots:  # the reports over every record made in this process while the workers draw
        reports = beside(record_reports, prep, run.opts, records, None, _provenance(run))
        run.kept.figures = draw_figures(prep, executor, records, run.summary, run.kept)
        run.kept.record_reports = reports.result()


def _summary(run: _Campaign, records: list[dict[str, Any]]) -> dict[str, Any]:
    """The summary document of ``records`` (pass rates, margins, worst cases with their replay commands)."""
    from ..engine.replay import campaign_replay
    from .summary import summarize_records

    spec, inputs = run.checked.spec, run.checked.inputs
    return summarize_records(records, run.checked.requirements, lambda k: campaign_replay(spec.source, k, inputs),
                             worst_n=max(spec.keep_worst, 5))  # fmt: skip


def _provenance(run: _Campaign) -> dict[str, Any]:
    """Where the run came from (git commit, packages, platform, FMU, seed, command line), collected once."""
    from ..reports.results_json import collect_provenance

    if run.provenance is None:
        inputs = run.checked.inputs
        spec = run.checked.spec
        run.provenance = collect_provenance(run.argv, inputs.fmu_path, fmu_sha256=inputs.fmu_sha256,
                                            seeds={"campaign": spec.seed})  # fmt: skip
        run.provenance["campaign"] = {"name": spec.name, "spec_identity": spec.identity()}  # (compare reads it)
    return run.provenance


def _records(prep: Prepared) -> list[dict[str, Any]]:
    by_index = {k: r for k, r in prep.store.records().items() if k < prep.spec.total}
    return [by_index[k] for k in sorted(by_index)]


def _finish(run: _Campaign, folder: OutputFolder, interrupted: Interrupted | None) -> int:
    """Summary and every output from the records (marked partial after an interrupt: no re-simulation shown);
    the terminal summary with its timing line; the manifest of what was written, once; the exit code."""
    from ..progress import stage_line
    from ..reports.model import exit_code
    from .finish import summary_text, timing_line, write_summary
    from .tail import mismatches, write_outputs

    prep = run.prep = run.prep or open_store(run.checked, run.opts, folder)
    pause_at("reports")
    stage_line("writing reports")
    if interrupted is not None:
        run.kept, run.summary = Kept(), None
        prep.store.close()
        prep.folder.clear("report/")  # no re-simulation: the previous report would not be this run's
    records = run.records if interrupted is None and run.records is not None else _records(prep)
    spec = prep.spec
    summary = run.summary or _summary(run, records)
    summary["resimulated"] = [x.index for x in run.kept.landings]
    summary["resimulation_mismatches"] = mismatches({r["index"]: r for r in records}, run.kept.landings)
    summary["partial"] = interrupted is not None
    summary["partial_reason"] = None if interrupted is None else (
        f"interrupted by {interrupted.signal_name} with {len(records)} of {spec.total} scenarios done; "
        "continue with --resume")  # fmt: skip
    provenance = _provenance(run)
    results, written = write_outputs(prep, run.opts, records, summary, run.kept, provenance)
    prep.timings_s["total"] = time.perf_counter() - run.wall0
    written += write_summary(prep, run.executor, summary, provenance, run.flown,
                             report_link="report/report.html" if run.kept.landings else None)  # fmt: skip
    folder.record([*prep.store.files, *written])
    print(summary_text(summary, prep.timings_s.get("sweep", 0.0), run.flown, run.executor))
    print(timing_line(prep.timings_s))
    print(f"outputs: {prep.out}/campaign.html, summary.json, junit.xml, results.json, results.jsonl"
          + (f"; failures and worst cases in {prep.out}/report/" if run.kept.landings else ""))  # fmt: skip
    if interrupted is not None:
        print(f"PARTIAL: {summary['partial_reason']}")
        return interrupted.exit_code
    return exit_code(results)
