"""Fly one scenario and check it: the unit of work every command shares (verify, campaigns, paper).

- :func:`preflight` checks everything before the first landing flies: the plant binding, each scenario's
  parameters against it, the controllers' signals (a user's ``module:Class`` made in a supervised child, never
  here: :func:`controller_signals`) and the requirement specs' signals and tags (bad input raises
  :class:`~slopeland.errors.SlopelandError`: exit code 2, nothing run);
- :func:`fly_and_check` runs one landing on the process's plant instance and evaluates the requirements that
  apply to it;
- :class:`Task` / :func:`verify_one` are the picklable unit a worker process runs (trace and recording written
  by the worker), and :func:`run_tasks` runs many on an executor, a crash or hang costing its own scenario only.
"""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slopeland.errors import OutputError, SlopelandError
from slopeland.verification.cosim.scenario import Scenario, validate_scenario
from slopeland.verification.cosim.trace import Trace
from slopeland.verification.executors import DEFAULT_TIME_LIMIT_S, Executor
from slopeland.verification.monitors.requirements import RequirementSources, as_sources, default_requirements_path
from slopeland.verification.monitors.results import ScenarioResult
from slopeland.verification.monitors.verdict import Verdict

__all__ = [
    "PlantCheck",
    "Task",
    "cached_requirements",
    "controller_signals",
    "default_requirements_path",
    "default_scenarios_path",
    "fly_and_check",
    "job_count",
    "preflight",
    "run_error",
    "run_tasks",
    "verify_one",
]


MAX_JOBS_PER_CORE = 4
"""Most worker processes per core (``--jobs``, ``--dask-local``; ``SLOPELAND_MAX_JOBS`` sets the maximum)."""


def job_count(jobs: int | None, items: int | None = None, flag: str = "--jobs") -> int:
    """Worker processes for ``items`` landings: ``jobs`` (None or 0: one per core), at most ``items`` and at most
    the maximum (:data:`MAX_JOBS_PER_CORE` per core, or ``SLOPELAND_MAX_JOBS``; capping past it says so)."""
    import os
    import sys

    from slopeland.verification.validation import env_limit

    cores = os.cpu_count() or 1
    limit = env_limit("SLOPELAND_MAX_JOBS", MAX_JOBS_PER_CORE * cores)
    wanted = jobs if jobs else cores
    if wanted > limit:
        print(f"note: {flag} {wanted} capped at {limit} worker processes ({MAX_JOBS_PER_CORE} per core; "
              "SLOPELAND_MAX_JOBS sets the maximum)", file=sys.stderr)  # fmt: skip
        wanted = limit
    return max(1, min(wanted, items) if items is not None else wanted)


def default_scenarios_path() -> Path:
    """The built-in scenario set (``requirements/scenarios/default.toml``)."""
    return default_requirements_path() / "scenarios" / "default.toml"


@functools.lru_cache(maxsize=4)
def cached_requirements(sources: RequirementSources) -> list:
    """The requirement specs of ``sources``, loaded once per process."""
    from slopeland.verification.monitors.requirements import load_requirements

    return load_requirements(sources)


@dataclass(frozen=True)
class PlantCheck:
    """What the preflight found about the plant: the conformance report and the warnings every report carries."""

    warnings: tuple[str, ...]
    """Unit notes of the binding, conformance notes (unbound parameters, read-back values) and skipped rows."""
    conformance: dict[str, Any]
    """``skipped`` (row -> why), ``contact_case`` and ``start`` (where the manoeuvres' start values came from)."""
    plant: dict[str, Any] = field(default_factory=dict)
    """Which plant: ``fmu`` and ``map`` paths, ``fmi_version``, ``model_identifier``."""


def preflight(scenarios: Iterable[Scenario], requirements: list, fmu_path: Path, map_path: Path | None, *,
              check_tags: bool = True, timeout_s: float | None = DEFAULT_TIME_LIMIT_S,
              quiet: bool = False) -> PlantCheck:  # fmt: skip
    """Check specs, controllers and plant binding before anything flies (raises SlopelandError).

    The FMU is loaded, initialised with the nominal start values and flown through the conformance manoeuvres
    once in a child process (:func:`probe_fmu`, cached), so an FMU no landing could use is bad input (exit 2),
    not an error in every scenario. A user's ``module:Class`` controllers are made in a supervised child too
    (:func:`controller_signals`, ``timeout_s`` each; None: not at all); when one cannot be made there, the
    requirements' signals are not checked against it (its scenarios end as errors with the reason).
    ``check_tags=False`` accepts requirement tags no scenario has (one run checked alone: they do not apply).
    The plant's warnings are printed on stderr (one line each) unless ``quiet``.
    """
    from slopeland.verification.cosim.mapping import bind_plant
    from slopeland.verification.cosim.probe import probe_fmu
    from slopeland.verification.cosim.runner import check_parameters_reachable
    from slopeland.verification.cosim.trace import STANDARD_SIGNALS
    from slopeland.verification.monitors.requirements import check_against

    binding = bind_plant(fmu_path, map_path)
    scenarios = list(scenarios)
    for scenario in scenarios:  # a parameter the plant cannot take is refused before the plant is flown at all
        check_parameters_reachable(scenario, binding)
    report = probe_fmu(binding)
    made = controller_signals(scenarios, timeout_s)
    signals = None if None in made else set(STANDARD_SIGNALS).union(known_controller_signals(), *made)
    tags = {tag for s in scenarios for tag in s.tags}
    if not check_tags:
        tags |= {tag for r in requirements for tag in r.applies_to}
    check_against(requirements, signals, tags)
    conformance = {"skipped": report.skips, "contact_case": report.contact_case, "start": report.start}
    identity = binding.identity
    plant = {"fmu": str(identity.path), "map": None if map_path is None else str(map_path),
             "fmi_version": identity.fmi_version, "model_identifier": identity.model_identifier}  # fmt: skip
    check = PlantCheck((*binding.notes, *report.warnings), conformance, plant)
    if not quiet:
        for warning in check.warnings:
            print(f"warning: plant {fmu_path.name}: {warning}", file=sys.stderr)
    return check


_USER_SIGNALS: dict[tuple[str, tuple[str, ...]], tuple[str, ...] | None] = {}
"""Signal names of the user controllers made in a child, by :func:`_user_key` (None: it could not be made)."""


def _user_key(scenario: Scenario) -> tuple[str, tuple[str, ...]]:
    """A user's controller class: its name and where its module is looked for (its settings do not name its
    signals, so a campaign dispersing them makes it once)."""
    return scenario.controller_name, scenario.controller_search_dirs


def _made_signals(scenario_data: dict[str, Any]) -> tuple[str, ...]:
    """In the child: make the scenario's controller (a user's class) and return its signal names."""
    from slopeland.verification.cosim.runner import controller_for

    return tuple(controller_for(validate_scenario(scenario_data, "controller probe")).signal_names)


def controller_signals(scenarios: Iterable[Scenario], timeout_s: float | None) -> list[tuple[str, ...] | None]:
    """Per scenario, the signal names of its controller: a built-in one made here, a user's ``module:Class`` made
    once per class (:func:`_user_key`, with the first such scenario's settings) in a supervised child with a time
    limit of ``timeout_s``, its code never run in this process; None for one that raised, exited, crashed or
    hung there (and for every user controller when ``timeout_s`` is None: none is made)."""
    from slopeland.verification.cosim.runner import controller_for
    from slopeland.verification.executors import PebbleExecutor

    scenarios = list(scenarios)
    for scenario in scenarios:
        key = _user_key(scenario)
        if ":" not in scenario.controller_name or key in _USER_SIGNALS or timeout_s is None:
            continue
        # "fork": a copy of this process with everything imported, one child per controller
        with PebbleExecutor(1, timeout_s, context="fork") as pool:
            (outcome,) = pool.run(_made_signals, [(0, scenario.data)])
        _USER_SIGNALS[key] = outcome.value if outcome.error is None else None
    return [tuple(controller_for(s).signal_names) if ":" not in s.controller_name
            else _USER_SIGNALS.get(_user_key(s)) for s in scenarios]  # fmt: skip


def known_controller_signals() -> set[str]:
    """The signals of every built-in controller: a requirement may name one even when the scenarios' own
    controllers lack it (those scenarios then get it as unverifiable); any other name is a typo."""
    from slopeland.controller import CONTROLLERS

    return {name for cls in CONTROLLERS.values() for name in cls().signal_names}


def check_pairs(requirements: list, scenarios: Iterable[Scenario], sources: Iterable[str] = ()) -> None:
    """Refuse a run in which no requirement applies to any scenario (nothing would be verified)."""
    from slopeland.errors import SpecError
    from slopeland.verification.monitors.requirements import applicable

    scenarios = list(scenarios)
    if not requirements:
        raise SpecError(f"{', '.join(sources) or 'requirements'}: no requirements to verify (empty)")
    if not any(applicable(r, s.tags) for r in requirements for s in scenarios):
        raise SpecError(
            f"nothing to verify: {len(requirements)} requirement(s) x {len(scenarios)} scenario(s) give no "
            "(requirement, scenario) pair (no requirement applies to any scenario's tags)"
        )


def fly_and_check(
    scenario: Scenario,
    fmu_path: str | Path,
    map_path: str | Path | None,
    requirements: str | Path | RequirementSources,
    timings: dict[str, float] | None = None,
    only: tuple[str, ...] = (),
) -> tuple[Trace, list[Verdict]]:
    """Run the landing on the process's plant instance and evaluate the requirements that apply to it.

    ``timings`` (if given) receives the seconds spent in ``simulation`` and ``monitors``; ``only`` (if not
    empty) restricts the requirements to these IDs.
    """
    from slopeland.verification.cosim.plant import get_plant
    from slopeland.verification.cosim.runner import run_scenario
    from slopeland.verification.monitors.requirements import evaluate_all

    start = time.perf_counter()
    trace = run_scenario(scenario, get_plant(fmu_path, map_path))
    middle = time.perf_counter()
    specs = [r for r in cached_requirements(as_sources(requirements)) if not only or r.id in only]
    verdicts = evaluate_all(specs, trace, scenario.id, scenario.tags)
    if timings is not None:
        timings["simulation"] = middle - start
        timings["monitors"] = time.perf_counter() - middle
    return trace, verdicts


def run_error(trace: Trace) -> str | None:
    """Why a run could not show its requirements (an FMI error ended it, or the plant broke its contract), or
    None."""
    reason = trace.metrics["end_reason"]
    if reason == "fmi_error":
        return f"FMI error: {trace.metrics['end_detail']}"
    if reason == "plant_contract":
        return f"plant contract violated: {trace.metrics['end_detail']}"
    return None


@dataclass(frozen=True)
class Task:
    """Everything a worker needs, as plain data (picklable for spawned processes).

    ``out_dir``: where the worker writes ``traces/<id>.parquet`` (and ``recordings/<id>.rrd`` when
    ``recordings``); None writes nothing. ``only``: the requirement IDs to check (empty: all of them).
    """

    scenario: dict[str, Any]
    source: str
    fmu_path: str
    map_path: str | None
    requirements: RequirementSources
    out_dir: str | None = None
    recordings: bool = False
    only: tuple[str, ...] = ()
    plot: str | None = None
    """Where in ``out_dir`` the worker draws the scenario's plot (None: no plot; the reports draw it)."""


def verify_one(task: Task) -> tuple[ScenarioResult, dict[str, float]]:
    """Fly one scenario, check its requirements, write its trace and recording; never raises for a bad landing."""
    scenario = validate_scenario(task.scenario, task.source)
    timings: dict[str, float] = {}
    try:
        trace, verdicts = fly_and_check(scenario, task.fmu_path, task.map_path, task.requirements, timings, task.only)
        if task.out_dir is not None:
            _write_outputs(Path(task.out_dir), trace, verdicts, task, timings)
    except OutputError:
        raise  # a full disk stops the run; it is not this scenario's failure
    except SlopelandError as exc:
        return ScenarioResult(scenario.id, scenario.data, None, [], error=str(exc)), timings
    return ScenarioResult(scenario.id, trace.scenario, trace, verdicts, error=run_error(trace)), timings


def _write_outputs(out: Path, trace: Trace, verdicts: list[Verdict], task: Task,
                   timings: dict[str, float]) -> None:  # fmt: skip
    from slopeland.verification.outdir import inside, replacing

    start = time.perf_counter()
    sid = trace.info.scenario_id
    with replacing(inside(out, "traces", f"{sid}.parquet")) as tmp:
        trace.to_parquet(tmp)
    timings["traces"] = time.perf_counter() - start
    requirements = cached_requirements(as_sources(task.requirements))
    if task.recordings:
        from slopeland.verification.recording import record_trace

        start = time.perf_counter()
        record_trace(inside(out, "recordings", f"{sid}.rrd"), trace, verdicts, requirements)
        timings["recordings"] = time.perf_counter() - start
    if task.plot is not None and len(trace) > 1:
        start = time.perf_counter()
        plotter, hints, checks = _plotter(as_sources(task.requirements))
        plotter.plot(trace, out / task.plot, verdicts, hints, checks)
        timings["plots"] = time.perf_counter() - start


@functools.lru_cache(maxsize=2)
def _plotter(sources: RequirementSources) -> tuple[Any, dict[str, str], dict[str, list]]:
    """This process's scenario plotter (its figure is drawn once) and the requirements' check summaries/signals."""
    from slopeland.verification.monitors.checked import checked_signals
    from slopeland.verification.reports.plots import ScenarioPlotter

    requirements = cached_requirements(sources)
    hints = {r.id: r.check_summary for r in requirements}
    return ScenarioPlotter(), hints, {r.id: checked_signals(r) for r in requirements}


def run_tasks(
    tasks: list[Task],
    executor: Executor,
    on_result: Callable[[ScenarioResult, dict[str, float]], None] | None = None,
) -> list[ScenarioResult]:
    """Run :func:`verify_one` for every task on ``executor``; results in task order.

    A task whose worker crashed, hung past the time limit or raised becomes an errored
    :class:`ScenarioResult` with the reason; ``on_result`` is called as each one finishes.
    """
    results: dict[int, ScenarioResult] = {}
    for outcome in executor.run(verify_one, enumerate(tasks)):
        if outcome.error is None:
            result, timings = outcome.value
        else:
            data = tasks[outcome.index].scenario
            result, timings = ScenarioResult(str(data.get("id")), data, None, [], error=outcome.error), {}
        results[outcome.index] = result
        if on_result is not None:
            on_result(result, timings)
    return [results[i] for i in range(len(tasks))]
