"""``slopeland verify``: every applicable (requirement, scenario) pair, scenarios on supervised worker processes.

Stages: load (requirements, scenario set) -> select (``--only``, ``--tags``, ``-k``; nothing left is bad input)
-> :func:`~slopeland.verification.pipeline.preflight` (bad input, ``--against`` included, ends with exit code 2
and nothing run) -> prepare ``--out`` (:class:`~slopeland.verification.reports.manifest.OutputFolder`: the
previous run's files removed, nothing else; files of others where this run writes, or a foreign folder,
refused unless ``--overwrite``) -> fly
(:func:`~slopeland.verification.pipeline.run_tasks` on a :class:`~slopeland.verification.executors.PebbleExecutor`,
also for ``--jobs 1``: a crashing FMU or a raising controller costs its own scenario, an ERR cell; a
scenario running past ``--timeout`` is killed, an ERR cell too) -> reports
-> with ``--against``, the comparison with that run. Exit code: 0 when every "must" requirement holds on every
non-baseline scenario, 1 when one fails (or such a scenario could not be run), 2 on bad input; with
``--against`` the comparison's (1 when a gating failure is new).

The output folder is owned by this run while it writes (:func:`~slopeland.verification.outdir.owned_folder`: a
second run into it stops with the holder's pid and command). SIGINT/SIGTERM stop the workers; the reports of the
scenarios that finished are written, marked partial, and the exit code is 130/143.
"""

from __future__ import annotations

import shlex
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from slopeland.verification.executors import DEFAULT_TIME_LIMIT_S, Interrupted
from slopeland.verification.monitors.requirements import BUILTIN, RequirementSources, as_sources
from slopeland.verification.monitors.results import RunResults, ScenarioResult
from slopeland.verification.monitors.selection import Selection
from slopeland.verification.pipeline import PlantCheck, Task, default_scenarios_path, job_count
from slopeland.verification.reports.manifest import OutputFolder

__all__ = ["VerifyOptions", "replay_commands", "verify_command"]


@dataclass(frozen=True)
class VerifyOptions:
    """What ``slopeland verify`` was asked to do (the CLI's flags, typed)."""

    requirements: tuple[Path | str, ...] = ()
    scenarios: Path | None = None
    map_path: Path | None = None
    jobs: int = 0
    out: Path = Path("out/verify")
    plots: bool = True
    recordings: bool = True
    timeout_s: float = DEFAULT_TIME_LIMIT_S
    selection: Selection = field(default_factory=Selection)
    against: Path | None = None
    junit_strict: bool = False
    overwrite: bool = False
    plant: Path | None = None
    fmi: int = 3


def verify_command(opts: VerifyOptions, fmu_path: Path, argv: list[str]) -> int:
    """Run the verification campaign and write every report; return the exit code."""
    from slopeland.verification.cosim.scenario import load_scenario_set
    from slopeland.verification.monitors.requirements import load_requirements
    from slopeland.verification.outdir import owned_folder
    from slopeland.verification.pipeline import check_pairs, preflight

    wall0 = time.perf_counter()
    sources = as_sources(opts.requirements or BUILTIN)
    requirements = opts.selection.requirements(load_requirements(sources))
    scenario_path = opts.scenarios or default_scenarios_path()
    every = load_scenario_set(scenario_path)
    scenarios = opts.selection.scenarios(every, lambda s: s.tags, lambda s: s.id)
    base = _base_run(opts.against)
    plant = preflight(every, requirements, fmu_path, opts.map_path, timeout_s=opts.timeout_s)
    check_pairs(requirements, scenarios, sources)
    with owned_folder(opts.out, shlex.join(argv)) as root:
        return _fly_and_report(opts, root, (fmu_path, scenario_path, sources), requirements, (every, scenarios),
                               base=base, argv=argv, wall0=wall0, plant=plant)  # fmt: skip


def _base_run(against: Path | None):
    """The ``--against`` run, checked before anything flies: a verify run's results.json (or None)."""
    from slopeland.errors import ConfigError
    from slopeland.verification.reports.compare import load_run

    if against is None:
        return None
    base = load_run(against)
    if base.kind != "verify":
        raise ConfigError(f"--against {against}: a {base.kind} run; verify compares with a verify run's results.json")
    return base


def _ready(opts: VerifyOptions, out: Path, planned: list[str]) -> OutputFolder:
    """The owned folder made ready: its manifest read, the previous run's files removed, this run's claimed."""
    folder = OutputFolder.open(out, overwrite=opts.overwrite)
    folder.clear()
    folder.claim(planned, survey=True)
    _note_foreign(folder)
    return folder


def _fly_and_report(opts: VerifyOptions, out: Path, inputs: tuple[Path, Path, RequirementSources],
                    requirements: list, sets: tuple[list, list], *, base, argv: list[str],
                    wall0: float, plant: PlantCheck) -> int:  # fmt: skip
    """In the owned folder: remove the previous run's files, fly, write every report; the exit code."""
    fmu_path, scenario_path, sources = inputs
    every, scenarios = sets
    folder: OutputFolder | None = None
    plots: dict[str, str] = {}
    jobs = job_count(opts.jobs, len(scenarios))
    try:  # an interrupt from here on (the folder is ours) still ends with (partial) reports
        plots = _plot_names([s.id for s in scenarios]) if opts.plots else {}
        folder = _ready(opts, out, _planned(opts, [s.id for s in scenarios], plots.values(), requirements))
        only = tuple(r.id for r in requirements) if opts.selection.only else ()
        map_path = str(opts.map_path) if opts.map_path else None
        tasks = [Task(s.data, f"{scenario_path} ({s.id})", str(fmu_path), map_path, sources, str(out),
                      opts.recordings, only, plots.get(s.id)) for s in scenarios]  # fmt: skip
    except Interrupted as exc:
        scenario_results, totals, interrupted = [], {}, exc
    else:
        scenario_results, totals, interrupted = _fly_all(tasks, jobs, opts.timeout_s)
    if folder is None:  # interrupted while it was made ready: now (a second interrupt ends the command at once)
        folder = _ready(opts, out, _planned(opts, [s.id for s in scenarios], plots.values(), requirements))
    results = RunResults(scenario_results, plant_warnings=list(plant.warnings), conformance=plant.conformance)
    if interrupted is not None:
        results.partial = (f"interrupted by {interrupted.signal_name} after {len(scenario_results)} of "
                           f"{len(scenarios)} scenarios; the reports cover the finished ones")  # fmt: skip
    results.provenance = _provenance(argv, fmu_path, scenarios, sources)
    results.replay = replay_commands(opts, scenario_path, sources, [s.id for s in every], [s.id for s in scenarios])
    results.timings_s.update({f"{k}_cpu": v for k, v in totals.items()})
    results.timings_s["campaign_wall"] = time.perf_counter() - wall0
    code = _report(opts, folder, results, requirements, base, jobs=jobs, wall0=wall0, plots=plots)
    if interrupted is not None:
        print(f"PARTIAL: {results.partial}")
        return interrupted.exit_code
    return code


def _report(opts: VerifyOptions, folder: OutputFolder, results: RunResults, requirements: list, base, *,
            jobs: int, wall0: float, plots: Mapping[str, str]) -> int:  # fmt: skip
    """Reports, the terminal table and (with ``--against``) the comparison; the manifest of what was written.
    ``plots``: scenario id -> the plot path its worker was asked to draw (those on disk are used)."""
    from slopeland.verification.reports import exit_code, write_reports
    from slopeland.verification.reports.results_json import artefacts
    from slopeland.verification.reports.terminal import verdict_table

    out = folder.root
    drawn = {s.scenario_id: out / plots[s.scenario_id] for s in results.scenarios
             if s.scenario_id in plots and (out / plots[s.scenario_id]).is_file()}  # fmt: skip
    folder.record([*drawn.values()] + [out / rel for s in results.scenarios
                                       for rel in artefacts(out, s.scenario_id).values() if rel])  # fmt: skip
    paths = write_reports(out, results, requirements, plots=opts.plots, junit_strict=opts.junit_strict,
                          scenario_plots=drawn, foreign=folder.foreign)  # fmt: skip
    results.timings_s["total_wall"] = time.perf_counter() - wall0
    folder.record(paths.values())
    print(verdict_table(results, requirements))
    print(_timing_line(results.timings_s, jobs))
    print(f"reports: {paths['html']}, {paths['junit']}, {paths['json']}; traces and recordings in {out}/")
    code = exit_code(results)
    if base is not None:
        code = _against(base, paths["json"], out)
        folder.record([out / "compare.json", out / "compare.html"])
    return code


def _note_foreign(folder: OutputFolder) -> None:
    """One line naming the files of others the run leaves in the folder (``--overwrite``)."""
    import sys

    from slopeland.verification.reports.manifest import shown

    if folder.foreign:
        print(f"note: {folder.root}: {len(folder.foreign)} file(s) slopeland did not write are left in place "
              f"(listed in outputs.json and report.html): {shown(folder.foreign)}", file=sys.stderr)  # fmt: skip


def _against(base, new_json: Path, out: Path) -> int:
    """Compare this run's results.json with ``base``; print the table, write compare.json/html; its exit code."""
    from slopeland.verification.campaign.wilson import wilson_interval
    from slopeland.verification.reports.compare import load_run, run_comparison

    comparison, text, _ = run_comparison(base, load_run(new_json), out, interval=wilson_interval)
    print("\n" + text)
    return comparison.exit_code


def _plot_names(scenario_ids: Sequence[str]) -> dict[str, str]:
    """Scenario id -> its plot's path in the output folder (the workers draw them)."""
    from slopeland.verification.reports.model import plot_name, scenario_keys

    return {sid: plot_name(key, sid) for sid, key in scenario_keys(scenario_ids).items()}


REPORT_FILES = ("junit.xml", "results.json", "report.html")
"""The reports of a verify output folder (beside plots/, traces/ and recordings/)."""


def _planned(opts: VerifyOptions, scenario_ids: Sequence[str], plots: Iterable[str], requirements: list) -> list[str]:
    """Every file this run may write (claimed before it flies; a killed run's are its own next time)."""
    from slopeland.verification.reports.model import safe_name
    from slopeland.verification.reports.results_json import ARTEFACTS

    kinds = [p for kind, p in ARTEFACTS.items() if opts.recordings or kind != "recording"]
    requirement_plots = [f"plots/requirement_{safe_name(r.id)}.png" for r in requirements] if opts.plots else []
    return [*REPORT_FILES, *(["compare.json", "compare.html"] if opts.against else []), *plots, *requirement_plots,
            *(p.format(sid) for sid in scenario_ids for p in kinds)]  # fmt: skip


def _provenance(argv: list[str], fmu_path: Path, scenarios: Sequence, sources: RequirementSources) -> dict:
    from slopeland.verification.reports.results_json import collect_provenance

    provenance = collect_provenance(argv, fmu_path, seeds={s.id: s.seed for s in scenarios})
    provenance["requirement_sources"] = list(sources)
    return provenance


def replay_commands(opts: VerifyOptions, scenario_path: Path, sources: RequirementSources, every: Sequence[str],
                    selected: Sequence[str]) -> dict[str, str]:  # fmt: skip
    """Per scenario, the ``slopeland verify`` command that flies it alone: ``-k`` matching exactly its id."""
    words = ["slopeland", "verify", "--scenarios", str(Path(scenario_path).resolve())]
    for source in sources:
        words += ["--requirements", source if source == BUILTIN else str(Path(source).resolve())]
    if opts.plant is not None:
        words += ["--plant", str(Path(opts.plant).resolve())]
    elif opts.fmi != 3:
        words += ["--fmi", str(opts.fmi)]
    if opts.map_path is not None:
        words += ["--map", str(Path(opts.map_path).resolve())]
    if opts.selection.only:
        words += ["--only", ",".join(opts.selection.only)]
    commands = {}
    for sid in selected:
        if any(ch.isspace() or ch in "()" for ch in sid) or sid.lower() in ("and", "or", "not"):
            continue  # no -k word can name it alone
        others = [o for o in every if o != sid and sid.lower() in o.lower()]
        expression = " and not ".join([sid, *others])
        commands[sid] = shlex.join([*words, "-k", expression, "--out", f"out/replay/{sid}"])
    return commands


def _fly_all(tasks: list[Task], jobs: int, timeout_s: float,
             ) -> tuple[list[ScenarioResult], dict[str, float], Interrupted | None]:  # fmt: skip
    """Every task on ``jobs`` supervised workers, with a progress line: results in task order, CPU totals, and
    the interrupt that stopped the run early (then the results are those that finished)."""
    from slopeland.verification.executors import PebbleExecutor, stop_on_signals
    from slopeland.verification.pipeline import run_tasks
    from slopeland.verification.progress import Progress, verdict_flags

    progress = Progress(len(tasks))
    totals: dict[str, float] = {}
    finished: list[ScenarioResult] = []

    def collect(result: ScenarioResult, timings: dict[str, float]) -> None:
        finished.append(result)
        for key, value in timings.items():
            totals[key] = totals.get(key, 0.0) + value
        failed = (v.severity for v in result.verdicts if not v.passed)
        progress.update(verdict_flags(failed, result.error is not None), result.scenario_id)

    try:
        with stop_on_signals(), PebbleExecutor(jobs, timeout_s) as pool:
            return run_tasks(tasks, pool, collect), totals, None
    except Interrupted as exc:
        order = {task.scenario["id"]: i for i, task in enumerate(tasks)}
        return sorted(finished, key=lambda r: order[r.scenario_id]), totals, exc
    finally:
        progress.close()


def _timing_line(t: dict[str, float], jobs: int) -> str:
    return (
        f"\nwall {t['total_wall']:.1f} s (campaign {t['campaign_wall']:.1f} s on {jobs} workers; CPU: simulation "
        f"{t.get('simulation_cpu', 0):.1f} s, monitors {t.get('monitors_cpu', 0):.2f} s, recordings "
        f"{t.get('recordings_cpu', 0):.1f} s, scenario plots {t.get('plots_cpu', 0):.1f} s; plots after the sweep "
        f"{t.get('plots', 0):.1f} s)"
    )
