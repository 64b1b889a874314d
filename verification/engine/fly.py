"""The worker side of the engine: fly one landing on the process's plant, check it, write what it keeps.

:func:`fly_one` is the function every executor runs for every command (one :class:`LandingTask` in, one
:class:`Landing` out). The plant is extracted and instantiated once per worker process (``get_plant``) and reused
for every landing that process flies; the requirement specs are loaded once per process too. :func:`fly_batch`
flies a tuple of tasks of one group in lockstep (same step size, controller and plant; docs/batching.md): the
engine groups the plan's tasks and hands the executors single tasks or batches.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path
from typing import Any

from slopeland.errors import OutputError, SlopelandError

from ..cosim.scenario import Scenario
from ..cosim.trace import Trace
from ..monitors.sources import RequirementSources, as_sources
from ..monitors.verdict import Verdict
from .landing import Landing, LandingTask, errored_record, flown_record

__all__ = ["cached_requirements", "check", "fly_and_check", "fly_batch", "fly_one", "run_error"]


@functools.lru_cache(maxsize=4)
def cached_requirements(sources: RequirementSources) -> list:
    """The requirement specs of ``sources``, loaded once per process (none: the monitors are not imported)."""
    if not sources:
        return []
    from ..monitors.requirements import load_requirements

    return load_requirements(sources)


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
    from ..cosim.plant import get_plant
    from ..cosim.runner import run_scenario

    start = time.perf_counter()
    trace = run_scenario(scenario, get_plant(fmu_path, map_path))
    if timings is not None:
        timings["simulation"] = time.perf_counter() - start
    return trace, check(trace, scenario, requirements, timings, only)


def check(trace: Trace, scenario: Scenario, requirements: str | Path | RequirementSources,
          timings: dict[str, float] | None = None, only: tuple[str, ...] = ()) -> list[Verdict]:  # fmt: skip
    """The verdicts of the requirements that apply to ``scenario`` on its ``trace`` (``only``: these IDs);
    ``timings["monitors"]`` the seconds it took."""
    start = time.perf_counter()
    specs = [r for r in cached_requirements(as_sources(requirements)) if not only or r.id in only]
    verdicts: list[Verdict] = []
    if specs:  # (none: the monitors are not imported)
        from ..monitors.requirements import evaluate_all

        verdicts = evaluate_all(specs, trace, scenario.id, scenario.tags)
    if timings is not None:
        timings["monitors"] = time.perf_counter() - start
    return verdicts


def run_error(trace: Trace) -> str | None:
    """Why a run could not show its requirements (an FMI error ended it, or the plant broke its contract), or
    None."""
    reason = trace.metrics["end_reason"]
    if reason == "fmi_error":
        return f"FMI error: {trace.metrics['end_detail']}"
    if reason == "plant_contract":
        return f"plant contract violated: {trace.metrics['end_detail']}"
    return None


def fly_one(task: LandingTask) -> Landing:
    """Fly one landing, check its requirements, write what the plan keeps; never raises for a bad landing (the
    record says why), only for a full disk (:class:`~slopeland.errors.OutputError`: it stops the run)."""
    fmu, mapping, sources = task.inputs.local_paths()
    timings: dict[str, float] = {}
    try:
        trace, verdicts = fly_and_check(task.scenario, fmu, mapping, sources, timings, task.keep.only)
        return _landing(task, trace, verdicts, sources, timings)
    except OutputError:
        raise  # a full disk stops the run; it is not this landing's failure
    except SlopelandError as exc:
        return _errored(task, exc, timings)


def fly_batch(tasks: tuple[LandingTask, ...], slots: int | None = None) -> list[Landing]:
    """Fly the landings of one group (:func:`~slopeland.verification.cosim.lockstep.group_key`) in lockstep on
    this process's plants, ``slots`` at a time (None: all; a landing that ends gives its slot to the next), check
    each and write what the plan keeps, as :func:`fly_one` does for one; a plant that cannot batch
    (:attr:`~slopeland.verification.cosim.plant.Plant.batchable`) flies them one at a time, and so do the landings
    still flying when the batch is cut short (see :func:`~..cosim.lockstep.fly_lockstep`)."""
    from ..cosim.lockstep import fly_lockstep
    from ..cosim.plant import get_plant, get_plants
    from ..executors import landing_time_limit_s
    from .batches import fitting

    if len(tasks) == 1 or slots == 1:
        return [fly_one(task) for task in tasks]
    fmu, mapping, sources = tasks[0].inputs.local_paths()
    if not get_plant(fmu, mapping).batchable:
        return [fly_one(task) for task in tasks]
    parts = fitting(tasks)
    if len(parts) > 1:  # the address space holds less than the whole batch at once
        return [landing for part in parts for landing in fly_batch(part, slots)]
    plants = get_plants(fmu, mapping, min(slots or len(tasks), len(tasks)))
    start = time.perf_counter()
    traces = fly_lockstep([task.scenario for task in tasks], plants, landing_time_limit_s())
    simulation_s = (time.perf_counter() - start) / len(tasks)
    out = []
    for task, trace in zip(tasks, traces, strict=True):
        timings = {"simulation": simulation_s}
        if trace is None:
            out.append(fly_one(task))
            continue
        try:
            if isinstance(trace, SlopelandError):
                raise trace
            verdicts = check(trace, task.scenario, sources, timings, task.keep.only)
            out.append(_landing(task, trace, verdicts, sources, timings))
        except OutputError:
            raise
        except SlopelandError as exc:
            out.append(_errored(task, exc, timings))
    return out


def _errored(task: LandingTask, exc: SlopelandError, timings: dict[str, float]) -> Landing:
    """The errored landing of a task that could not fly or be checked (its record says why)."""
    sid = task.scenario.id
    return Landing(task.index, sid, errored_record(task.index, sid, str(exc)), None, timings)


def _landing(task: LandingTask, trace: Trace, verdicts: list[Verdict], sources: RequirementSources,
             timings: dict[str, float]) -> Landing:  # fmt: skip
    """The landing of a flown task, with what its plan keeps written (a full disk raises OutputError: it stops
    the run)."""
    keep = task.keep
    if keep.folder is not None:
        _write_kept(task, trace, verdicts, sources, timings)
    record = flown_record(task.index, trace, verdicts, run_error(trace))
    return Landing(task.index, task.scenario.id, record, trace if keep.trace else None, timings)


def _write_kept(task: LandingTask, trace: Trace, verdicts: list[Verdict], sources: RequirementSources,
                timings: dict[str, float]) -> None:  # fmt: skip
    """``traces/<id>.parquet``, the recording and the scenario plot the plan keeps, into its folder."""
    from ..outdir import inside, replacing

    keep, sid = task.keep, trace.info.scenario_id
    out = Path(keep.folder)
    start = time.perf_counter()
    with replacing(inside(out, "traces", f"{sid}.parquet")) as tmp:
        trace.to_parquet(tmp)
    timings["traces"] = time.perf_counter() - start
    if keep.recordings:
        from ..recording import record_trace

        start = time.perf_counter()
        record_trace(inside(out, "recordings", f"{sid}.rrd"), trace, verdicts, cached_requirements(sources))
        timings["recordings"] = time.perf_counter() - start
    plot = keep.plots.get(sid)
    if plot is not None and len(trace) > 1:
        start = time.perf_counter()
        plotter, hints, checks = _plotter(sources)
        plotter.plot(trace, out / plot, verdicts, hints, checks)
        timings["plots"] = time.perf_counter() - start


@functools.lru_cache(maxsize=2)
def _plotter(sources: RequirementSources) -> tuple[Any, dict[str, str], dict[str, list]]:
    """This process's scenario plotter (its figure is drawn once) and the requirements' check summaries/signals."""
    from ..monitors.checked import checked_signals
    from ..reports.plots import ScenarioPlotter

    requirements = cached_requirements(sources)
    hints = {r.id: r.check_summary for r in requirements}
    return ScenarioPlotter(), hints, {r.id: checked_signals(r) for r in requirements}
