"""``slopeland verify``: every applicable (requirement, scenario) pair, scenarios on supervised worker processes.

Stages: load (requirements, scenario set) -> :func:`~slopeland.verification.pipeline.preflight` (bad input
ends with exit code 2 and nothing run) -> fly (:func:`~slopeland.verification.pipeline.run_tasks` on a
:class:`~slopeland.verification.executors.PebbleExecutor`, also for ``--jobs 1``: a crashing FMU or a raising
controller costs its own scenario, an ERR cell; a scenario running past ``--timeout`` is killed, an ERR cell too)
-> reports. Exit code: 0 when every "must" requirement holds on every non-baseline scenario, 1 when one fails (or
such a scenario could not be run), 2 on bad input.

The output folder is owned by this run while it writes (:func:`~slopeland.verification.outdir.owned_folder`: a
second run into it stops with the holder's pid and command). SIGINT/SIGTERM stop the workers; the reports of the
scenarios that finished are written, marked partial, and the exit code is 130/143.
"""

from __future__ import annotations

import os
import shlex
import time
from dataclasses import dataclass
from pathlib import Path

from slopeland.verification.executors import DEFAULT_TIME_LIMIT_S, Interrupted
from slopeland.verification.monitors.requirements import BUILTIN, as_sources
from slopeland.verification.monitors.results import RunResults, ScenarioResult
from slopeland.verification.pipeline import Task, default_scenarios_path

__all__ = ["VerifyOptions", "verify_command"]


@dataclass(frozen=True)
class VerifyOptions:
    """What ``slopeland verify`` was asked to do (the CLI's flags, typed)."""

    requirements: Path | None = None
    scenarios: Path | None = None
    map_path: Path | None = None
    jobs: int = 0
    out: Path = Path("out/verify")
    plots: bool = True
    recordings: bool = True
    timeout_s: float = DEFAULT_TIME_LIMIT_S


def verify_command(opts: VerifyOptions, fmu_path: Path, argv: list[str]) -> int:
    """Run the verification campaign and write every report; return the exit code."""
    from slopeland.verification.cosim.scenario import load_scenario_set
    from slopeland.verification.monitors.requirements import load_requirements
    from slopeland.verification.outdir import owned_folder
    from slopeland.verification.pipeline import check_pairs, preflight
    from slopeland.verification.reports import exit_code, write_reports
    from slopeland.verification.reports.results_json import collect_provenance
    from slopeland.verification.reports.terminal import verdict_table

    wall0 = time.perf_counter()
    sources = as_sources(opts.requirements or BUILTIN)
    requirements = load_requirements(sources)
    scenario_path = opts.scenarios or default_scenarios_path()
    scenarios = load_scenario_set(scenario_path)
    preflight(scenarios, requirements, fmu_path, opts.map_path)
    check_pairs(requirements, scenarios, sources)
    with owned_folder(opts.out, command=shlex.join(argv)) as out:
        map_path = str(opts.map_path) if opts.map_path else None
        tasks = [Task(s.data, f"{scenario_path} ({s.id})", str(fmu_path), map_path, sources, str(out),
                      opts.recordings) for s in scenarios]  # fmt: skip
        jobs = min(opts.jobs if opts.jobs > 0 else (os.cpu_count() or 1), len(tasks))
        scenario_results, totals, interrupted = _fly_all(tasks, jobs, opts.timeout_s)
        results = RunResults(scenario_results)
        if interrupted is not None:
            results.partial = (f"interrupted by {interrupted.signal_name} after {len(scenario_results)} of "
                               f"{len(tasks)} scenarios; the reports cover the finished ones")  # fmt: skip
        results.provenance = collect_provenance(argv, fmu_path, seeds={s.id: s.seed for s in scenarios})
        results.timings_s.update({f"{k}_cpu": v for k, v in totals.items()})
        results.timings_s["campaign_wall"] = time.perf_counter() - wall0
        paths = write_reports(out, results, requirements, plots=opts.plots)
    results.timings_s["total_wall"] = time.perf_counter() - wall0
    print(verdict_table(results, requirements))
    print(_timing_line(results.timings_s, jobs))
    print(f"reports: {paths['html']}, {paths['junit']}, {paths['json']}; traces and recordings in {out}/")
    if interrupted is not None:
        print(f"PARTIAL: {results.partial}")
        return interrupted.exit_code
    return exit_code(results)


def _fly_all(tasks: list[Task], jobs: int, timeout_s: float,
             ) -> tuple[list[ScenarioResult], dict[str, float], Interrupted | None]:  # fmt: skip
    """Every task on ``jobs`` supervised workers, with a progress line: results in task order, CPU totals, and
    the interrupt that stopped the run early (then the results are those that finished)."""
    from slopeland.verification.executors import PebbleExecutor, stop_on_signals
    from slopeland.verification.pipeline import run_tasks
    from slopeland.verification.progress import Progress

    progress = Progress(len(tasks))
    totals: dict[str, float] = {}
    finished: list[ScenarioResult] = []

    def collect(result: ScenarioResult, timings: dict[str, float]) -> None:
        finished.append(result)
        for key, value in timings.items():
            totals[key] = totals.get(key, 0.0) + value
        failed = result.error is not None or any(not v.passed for v in result.verdicts)
        progress.update(failed, result.scenario_id)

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
        f"{t.get('recordings_cpu', 0):.1f} s; plots {t.get('plots', 0):.1f} s)"
    )
