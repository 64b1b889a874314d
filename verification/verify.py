"""``slopeland verify``: every applicable (requirement, scenario) pair, scenarios in parallel over processes.

Everything is checked before the first landing flies (requirement specs against the trace signals and the
scenario tags, scenarios, controllers, the plant binding), so bad input ends with exit code 2 and nothing run.
Workers fly their scenario, evaluate its requirements, and write its trace (Parquet) and Rerun recording; the
parent gathers the results and writes the reports. Exit code: 0 when every "must" requirement holds on every
non-baseline scenario, 1 when one fails (or such a scenario could not be run), 2 on bad input.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slopeland.errors import SlopelandError
from slopeland.verification.cosim.scenario import Scenario, load_scenario_set, validate_scenario
from slopeland.verification.monitors.results import RunResults, ScenarioResult


def default_requirements_path() -> Path:
    """The built-in requirement specs (``requirements/*.toml`` shipped in the package)."""
    import slopeland.requirements

    return Path(slopeland.requirements.__file__).resolve().parent


def default_scenarios_path() -> Path:
    """The built-in scenario set (``requirements/scenarios/default.toml``)."""
    return default_requirements_path() / "scenarios" / "default.toml"


@dataclass(frozen=True)
class Task:
    """Everything a worker needs, as plain data (picklable for spawned processes)."""

    scenario: dict[str, Any]
    source: str
    fmu_path: str
    map_path: str | None
    requirements_path: str
    out_dir: str
    recordings: bool


def verify_one(task: Task) -> tuple[ScenarioResult, dict[str, float]]:
    """Fly one scenario, check its requirements, write its trace and recording; never raises for a bad landing."""
    from slopeland.verification.pipeline import fly_and_check, run_error

    scenario = validate_scenario(task.scenario, task.source)
    timings: dict[str, float] = {}
    out = Path(task.out_dir)
    try:
        trace, verdicts = fly_and_check(scenario, task.fmu_path, task.map_path, task.requirements_path, timings)
        start = time.perf_counter()
        (out / "traces").mkdir(parents=True, exist_ok=True)
        trace.to_parquet(out / "traces" / f"{scenario.id}.parquet")
        timings["traces"] = time.perf_counter() - start
        if task.recordings:
            from slopeland.verification.recording.writer import record_trace

            start = time.perf_counter()
            record_trace(out / "recordings" / f"{scenario.id}.rrd", trace, verdicts)
            timings["recordings"] = time.perf_counter() - start
    except SlopelandError as exc:
        return ScenarioResult(scenario.id, scenario.data, None, [], error=str(exc)), timings
    return ScenarioResult(scenario.id, trace.scenario, trace, verdicts, error=run_error(trace)), timings


def _preflight(scenarios: list[Scenario], requirements: list, fmu_path: Path, map_path: Path | None) -> None:
    """Check specs, controllers and plant binding before anything flies (raises SlopelandError)."""
    from slopeland.verification.cosim.mapping import REAL_OUTPUTS, bind_plant
    from slopeland.verification.cosim.runner import MEASUREMENT_COLUMNS, check_parameters_reachable, controller_for
    from slopeland.verification.monitors.requirements import check_against

    binding = bind_plant(fmu_path, map_path)
    signals = {"t", *REAL_OUTPUTS, "contact", "setpoint", "alpha", *MEASUREMENT_COLUMNS, "u1", "u2"}
    signals |= {"phi_deg", "alpha_deg", "roll_error_deg", "track_error"}
    for scenario in scenarios:
        signals |= set(controller_for(scenario).signal_names)
        check_parameters_reachable(scenario, binding)
    tags = {tag for s in scenarios for tag in s.tags}
    check_against(requirements, signals, tags)


def _run_all(tasks: list[Task], jobs: int) -> tuple[list[ScenarioResult], dict[str, float]]:
    from slopeland.verification.progress import Progress

    progress = Progress(len(tasks))
    results: dict[str, ScenarioResult] = {}
    totals: dict[str, float] = {}

    def collect(result: ScenarioResult, timings: dict[str, float]) -> None:
        results[result.scenario_id] = result
        for key, value in timings.items():
            totals[key] = totals.get(key, 0.0) + value
        failed = result.error is not None or any(not v.passed for v in result.verdicts)
        progress.update(failed, result.scenario_id)

    if jobs <= 1 or len(tasks) <= 1:
        for task in tasks:
            collect(*verify_one(task))
    else:
        from slopeland.verification.executors import PebbleExecutor

        # supervised workers: a crashing FMU fails its own scenario only, never the other in-flight ones
        with PebbleExecutor(jobs) as pool:
            for outcome in pool.run(verify_one, enumerate(tasks)):
                if outcome.error is None:
                    collect(*outcome.value)
                else:
                    task = tasks[outcome.index]
                    sid = task.scenario["id"]
                    collect(ScenarioResult(sid, task.scenario, None, [], error=outcome.error), {})
    progress.close()
    order = [t.scenario["id"] for t in tasks]
    return [results[sid] for sid in order], totals


def verify_command(args: argparse.Namespace, fmu_path: Path, argv: list[str]) -> int:
    """Run the verification campaign and write every report; return the exit code."""
    from slopeland.verification.monitors.requirements import load_requirements
    from slopeland.verification.reports import exit_code, write_reports
    from slopeland.verification.reports.results_json import collect_provenance
    from slopeland.verification.reports.terminal import verdict_table

    wall0 = time.perf_counter()
    req_path = args.requirements or default_requirements_path()
    requirements = load_requirements(req_path)
    scenarios = load_scenario_set(args.scenarios or default_scenarios_path())
    _preflight(scenarios, requirements, fmu_path, args.map)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = args.jobs if args.jobs and args.jobs > 0 else (os.cpu_count() or 1)
    tasks = [
        Task(
            s.data,
            f"{args.scenarios or default_scenarios_path()} ({s.id})",
            str(fmu_path),
            str(args.map) if args.map else None,
            str(req_path),
            str(out),
            not args.no_rrd,
        )
        for s in scenarios
    ]
    scenario_results, totals = _run_all(tasks, min(jobs, len(tasks)))
    results = RunResults(scenario_results)
    results.provenance = collect_provenance(argv, fmu_path, seeds={s.id: s.seed for s in scenarios})
    results.timings_s.update({f"{k}_cpu": v for k, v in totals.items()})
    results.timings_s["campaign_wall"] = time.perf_counter() - wall0
    paths = write_reports(out, results, requirements, plots=not args.no_plots)
    results.timings_s["total_wall"] = time.perf_counter() - wall0
    print(verdict_table(results, requirements))
    t = results.timings_s
    print(
        f"\nwall {t['total_wall']:.1f} s (campaign {t['campaign_wall']:.1f} s on {jobs} workers; CPU: simulation "
        f"{t.get('simulation_cpu', 0):.1f} s, monitors {t.get('monitors_cpu', 0):.2f} s, recordings "
        f"{t.get('recordings_cpu', 0):.1f} s; plots {t.get('plots', 0):.1f} s)"
    )
    print(f"reports: {paths['html']}, {paths['junit']}, {paths['json']}; traces and recordings in {out}/")
    return exit_code(results)
