"""Fly one scenario and check its requirements: the unit of work of `verify`, campaigns and `paper`."""

from __future__ import annotations

import functools
import time
from pathlib import Path

from slopeland.verification.cosim.scenario import Scenario
from slopeland.verification.cosim.trace import Trace
from slopeland.verification.monitors.verdict import Verdict


@functools.lru_cache(maxsize=4)
def cached_requirements(path: str) -> list:
    """The requirement specs at ``path``, loaded once per process."""
    from slopeland.verification.monitors.requirements import load_requirements

    return load_requirements(path)


def fly_and_check(
    scenario: Scenario,
    fmu_path: str | Path,
    map_path: str | Path | None,
    requirements_path: str | Path,
    timings: dict[str, float] | None = None,
) -> tuple[Trace, list[Verdict]]:
    """Run the landing on the process's plant instance and evaluate the requirements that apply to it.

    ``timings`` (if given) receives the seconds spent in ``simulation`` and ``monitors``.
    """
    from slopeland.verification.cosim.plant import get_plant
    from slopeland.verification.cosim.runner import run_scenario
    from slopeland.verification.monitors.requirements import evaluate_all

    start = time.perf_counter()
    trace = run_scenario(scenario, get_plant(fmu_path, map_path))
    middle = time.perf_counter()
    verdicts = evaluate_all(cached_requirements(str(requirements_path)), trace, scenario.id, scenario.tags)
    if timings is not None:
        timings["simulation"] = middle - start
        timings["monitors"] = time.perf_counter() - middle
    return trace, verdicts


def run_error(trace: Trace) -> str | None:
    """Why a run could not show its requirements (an FMI error ended it), or None."""
    if trace.metrics["end_reason"] == "fmi_error":
        return f"FMI error: {trace.metrics['end_detail']}"
    return None
