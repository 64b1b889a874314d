"""``slopeland verify``: every applicable (requirement, scenario) pair, scenarios on supervised worker processes.

Stages: load -> select (``--only``, ``--tags``, ``-k``; nothing left is bad input) -> ``preflight`` (bad input,
``--against`` included: exit 2, nothing run) -> own ``--out`` (``owned_run``: the previous run's files removed,
others' refused unless ``--overwrite``) -> fly (supervised processes, also for ``--jobs 1``: a crashing FMU, a
raising controller or a scenario past ``--timeout`` is its own ERR cell) -> the results and their one view ->
the failed requirements' overlays on the same workers -> reports (one call) -> with ``--against``, the
comparison. Exit code: 0 when every "must" holds on every non-baseline scenario, 1 when one fails (or could not
be run), 2 on bad input; with ``--against`` the comparison's. SIGINT or SIGTERM once the folder is owned (a
second run into it stops with the holder's pid) writes the reports of the finished scenarios, partial; 130/143.
"""

from __future__ import annotations

import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path

from .engine import Keep, Landing, Plan, PlantCheck, RunInputs, default_scenarios_path, owned_run, scenario_result
from .executors import DEFAULT_TIME_LIMIT_S, Interrupted, pause_at
from .monitors.requirements import BUILTIN, as_sources
from .monitors.results import RunResults
from .monitors.selection import Selection
from .options import FleetOptions, JUnitOptions, param
from .reports.manifest import OutputFolder

__all__ = ["VerifyOptions", "verify_command"]

REPORT_FILES = ("junit.xml", "results.json", "report.html")  # the reports, beside plots/, traces/, recordings/


@dataclass(frozen=True, kw_only=True)
class VerifyOptions(FleetOptions, JUnitOptions):
    """What ``slopeland verify`` was asked to do beyond the shared options (the CLI's flags, typed)."""

    scenarios: Path | None = None
    tags: tuple[str, ...] = ()
    keyword: str | None = None
    against: Path | None = None

    @property
    def selection(self) -> Selection:
        return Selection(self.only, self.tags, self.keyword)

    @property
    def limit_s(self) -> float:
        return param("timeout_s", self.timeout_s, defaults={"timeout_s": DEFAULT_TIME_LIMIT_S})


@dataclass
class _Run:
    """One verify run: what it flies and what finished so far (the partial reports read it)."""

    opts: VerifyOptions
    inputs: RunInputs
    requirements: list
    every: list
    scenarios: list
    argv: list[str]
    plant: PlantCheck
    base: object = None  # the --against run (None: no comparison)
    plots: dict[str, str] = field(default_factory=dict)
    overlays: dict[str, Path] | None = None  # drawn by the workers after the landings (None: with the reports)
    overlays_s: float = 0.0
    results: RunResults | None = None  # once every landing has flown: their results and their one view
    view: object = None
    landings: list[Landing] = field(default_factory=list)
    ready: bool = False
    jobs: int = 0
    wall0: float = field(default_factory=time.perf_counter)


def verify_command(opts: VerifyOptions, fmu_path: Path, argv: list[str]) -> int:
    """Run the verification campaign and write every report; return the exit code."""
    from .cosim.scenario import load_scenario_set
    from .engine import check_pairs, preflight
    from .monitors.requirements import load_requirements
    from .reports.compare import load_verify_run
    from .reports.model import plot_name, scenario_keys

    wall0 = time.perf_counter()
    sources = as_sources(opts.requirements or BUILTIN)
    requirements = opts.selection.requirements(load_requirements(sources))
    every = load_scenario_set(opts.scenarios or default_scenarios_path())
    scenarios = opts.selection.scenarios(every, lambda s: s.tags, lambda s: s.id)
    base = load_verify_run(opts.against, "--against") if opts.against else None
    plant = preflight(every, requirements, fmu_path, opts.map_path, timeout_s=opts.limit_s)
    check_pairs(requirements, scenarios, sources)
    inputs = RunInputs.of(fmu_path, opts.map_path, sources, plant=opts.plant, fmi=opts.fmi)
    run = _Run(opts, inputs, requirements, every, scenarios, argv, plant, base, wall0=wall0)
    if opts.plots:
        run.plots = {sid: plot_name(key, sid) for sid, key in scenario_keys([s.id for s in scenarios]).items()}
    return owned_run(opts.out or Path("out/verify"), shlex.join(argv), lambda folder: _fly(run, folder),
                     lambda folder, exc: _report(run, folder, exc), overwrite=opts.overwrite)  # fmt: skip


def _ready(run: _Run, folder: OutputFolder) -> None:
    """The owned folder made ready: the previous run's files removed, this run's claimed, others' named."""
    import sys

    from .reports.manifest import shown
    from .reports.model import safe_name
    from .reports.results_json import ARTEFACTS

    opts = run.opts
    kinds = [p for kind, p in ARTEFACTS.items() if opts.recordings or kind != "recording"]
    requirement_plots = [f"plots/requirement_{safe_name(r.id)}.png" for r in run.requirements] if opts.plots else []
    folder.clear()
    compare = ["compare.json", "compare.html"] if opts.against else []
    folder.claim([*REPORT_FILES, *compare, *run.plots.values(), *requirement_plots,
                  *(p.format(s.id) for s in run.scenarios for p in kinds)], survey=True)  # fmt: skip
    run.ready = True
    if folder.foreign:
        print(f"note: {folder.root}: {len(folder.foreign)} file(s) slopeland did not write are left in place "
              f"(listed in outputs.json and report.html): {shown(folder.foreign)}", file=sys.stderr)  # fmt: skip


def _fly(run: _Run, folder: OutputFolder) -> int:
    """In the owned folder: make it ready, fly every scenario with a progress line, write the reports."""
    from .engine import executor_for, fly
    from .engine.overlays import draw_overlays
    from .progress import Progress, verdict_flags
    from .reports.model import build_view

    _ready(run, folder)
    pause_at("planned")
    only = tuple(r.id for r in run.requirements) if run.opts.only else ()
    keep = Keep(trace=True, folder=str(folder.root), recordings=run.opts.recordings, plots=run.plots, only=only)
    progress = Progress(len(run.scenarios))

    def collect(landing: Landing) -> None:
        run.landings.append(landing)
        progress.update(verdict_flags(landing.failed_severities, landing.error is not None), landing.scenario_id)
        pause_at("flying")

    try:
        with executor_for(run.opts.where, len(run.scenarios), run.opts.limit_s, plots=run.opts.plots) as executor:
            run.jobs = executor.workers
            fly(Plan.of(run.scenarios, run.inputs, keep), executor, collect)
            progress.close()
            run.results = _results(run)
            run.view = build_view(run.results, run.requirements)
            if run.opts.plots:
                run.overlays, run.overlays_s = draw_overlays(run.view, run.requirements, folder.root,
                                                             run.inputs.requirements, executor)  # fmt: skip
    finally:
        progress.close()
    return _report(run, folder, None)


def _results(run: _Run) -> RunResults:
    """The finished landings as the reports' results (index order)."""
    data, landings = {s.id: s.data for s in run.scenarios}, sorted(run.landings, key=lambda x: x.index)
    return RunResults([scenario_result(x.record, data[x.scenario_id], x.trace) for x in landings],
                      plant_warnings=list(run.plant.warnings), conformance=run.plant.conformance)  # fmt: skip


def _report(run: _Run, folder: OutputFolder, interrupted: Interrupted | None) -> int:
    """The reports of what finished (marked partial after an interrupt), the terminal table and the manifest of
    what was written, in one call each; the exit code."""
    from .campaign.wilson import wilson_interval
    from .engine.replay import verify_replays
    from .reports import write_reports
    from .reports.results_json import artefacts, collect_provenance
    from .reports.terminal import verify_summary

    if not run.ready:  # interrupted while the folder was made ready: now (a second interrupt ends it at once)
        _ready(run, folder)
    pause_at("reports")
    out = folder.root
    results = run.results if run.results is not None else _results(run)  # (interrupted before all flew: what did)
    if interrupted is not None:
        results.partial = (f"interrupted by {interrupted.signal_name} after {len(results.scenarios)} of "
                           f"{len(run.scenarios)} scenarios; the reports cover the finished ones")  # fmt: skip
    results.provenance = collect_provenance(run.argv, run.inputs.fmu_path, fmu_sha256=run.inputs.fmu_sha256,
                                            seeds={s.id: s.seed for s in run.scenarios})  # fmt: skip
    results.provenance["requirement_sources"] = list(run.inputs.requirements)
    results.replay = verify_replays(run.opts.scenarios or default_scenarios_path(), run.inputs, run.opts.only,
                                    [s.id for s in run.every], [s.id for s in run.scenarios])  # fmt: skip
    for key in {key for landing in run.landings for key in landing.timings_s}:
        results.timings_s[f"{key}_cpu"] = sum(landing.timings_s.get(key, 0.0) for landing in run.landings)
    results.timings_s["campaign_wall"] = time.perf_counter() - run.wall0 - run.overlays_s
    if run.overlays is not None:
        results.timings_s["overlays"] = run.overlays_s
    drawn = {sid: out / name for sid, name in run.plots.items() if (out / name).is_file()}
    report = write_reports(out, results, run.requirements, plots=run.opts.plots, junit_strict=run.opts.junit_strict,
                           scenario_plots=drawn, requirement_plots=run.overlays, foreign=folder.foreign,
                           against=run.base, interval=wilson_interval, claim=folder.claim, view=run.view)  # fmt: skip
    results.timings_s["total_wall"] = time.perf_counter() - run.wall0
    folder.record([*report.paths.values(), *(out / rel for s in results.scenarios
                                             for rel in artefacts(out, s.scenario_id).values() if rel)])  # fmt: skip
    print(verify_summary(report, results.timings_s, run.jobs, out))
    if interrupted is not None:
        print(f"PARTIAL: {results.partial}")
        return interrupted.exit_code
    return report.exit_code
