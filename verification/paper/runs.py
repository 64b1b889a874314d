"""The paper's experiments flown through the engine like verify's: :class:`PaperRuns` and :func:`run_paper`.

The experiments are the scenario set ``requirements/scenarios/paper.toml``; :func:`check_paper_set` makes sure it
holds every experiment the tables and figures need, configured as its id says. Each one flies through the engine
like ``slopeland verify``'s (:func:`~slopeland.verification.engine.fly`: runner, requirement monitors, Parquet
trace) on supervised worker processes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from slopeland.errors import ConfigError

from ..cosim.scenario import Scenario, load_scenario_set
from ..cosim.trace import Trace
from ..monitors.requirements import BUILTIN, as_sources, default_requirements_path
from ..monitors.results import ScenarioResult
from .reference import (
    CONTROLLERS,
    SETPOINTS_PER_S,
    SLOPE_SETPOINT_PER_S,
    SLOPES_DEG,
    flat_id,
    slope_id,
)

if TYPE_CHECKING:
    from ..monitors.requirements import Requirement

__all__ = ["PaperRuns", "check_paper_set", "default_paper_scenarios_path", "run_paper"]


def default_paper_scenarios_path() -> Path:
    """The built-in paper scenario set (``requirements/scenarios/paper.toml``)."""
    return default_requirements_path() / "scenarios" / "paper.toml"


def _expected() -> dict[str, tuple[float, float, str, str]]:
    """Scenario ID -> (setpoint, slope, controller, drift compensation) of every experiment the paper reports."""
    out = {flat_id(sp, c): (sp, 0.0, c, "paper") for c in CONTROLLERS for sp in SETPOINTS_PER_S}
    out |= {slope_id(a, c): (SLOPE_SETPOINT_PER_S, a, c, "paper") for c in CONTROLLERS for a in SLOPES_DEG}
    out |= {slope_id(a, "indi", True): (SLOPE_SETPOINT_PER_S, a, "indi", "off") for a in SLOPES_DEG}
    return out


def check_paper_set(scenarios: list[Scenario], source: str) -> None:
    """Raise ConfigError unless the set holds every paper experiment, each configured as its ID says."""
    by_id = {s.id: s for s in scenarios}
    for sid, (setpoint, slope, controller, drift) in _expected().items():
        s = by_id.get(sid)
        if s is None:
            raise ConfigError(f"{source}: paper experiment {sid!r} is missing")
        got = (s.setpoint_per_s, s.slope_deg, s.controller_name, s.controller_settings.get("drift_compensation"))
        want = (setpoint, slope, controller, None if drift == "paper" else drift)
        if got != want:
            raise ConfigError(
                f"{source} ({sid}): expected setpoint, slope, controller, drift_compensation = {want}, got {got}"
            )


@dataclass
class PaperRuns:
    """The paper experiments' results by scenario ID, and the requirements they were checked against."""

    results: dict[str, ScenarioResult]
    requirements: list[Requirement] = field(default_factory=list)
    wall_s: float = 0.0

    def result(self, scenario_id: str) -> ScenarioResult:
        return self.results[scenario_id]

    def trace(self, scenario_id: str) -> Trace | None:
        return self.results[scenario_id].trace

    def metric(self, scenario_id: str, name: str) -> float | None:
        """A metric of one landing (None when the run errored or the metric is undefined)."""
        trace = self.trace(scenario_id)
        value = None if trace is None else trace.metrics.get(name)
        return None if value is None else float(value)

    def failed_requirements(self, scenario_id: str) -> list[str]:
        """IDs of the requirements that failed on this landing (an errored run lists ``run``)."""
        result = self.results[scenario_id]
        failed = [v.requirement_id for v in result.verdicts if not v.passed]
        return ["run", *failed] if result.error else failed

    def passed(self, scenario_id: str, requirement_id: str) -> bool:
        """True when the requirement was checked on this landing and held."""
        verdicts = [v for v in self.results[scenario_id].verdicts if v.requirement_id == requirement_id]
        return bool(verdicts) and all(v.passed for v in verdicts)


def run_paper(
    fmu_path: str | Path,
    out_dir: str | Path,
    scenarios_path: str | Path | None = None,
    map_path: str | Path | None = None,
    claim: Callable[[list[str]], None] | None = None,
) -> PaperRuns:
    """Fly every paper experiment like ``slopeland verify`` does (traces into ``out_dir/traces``).

    ``claim`` is told the traces this writes (paths in ``out_dir``) once everything is checked, before the first
    landing flies."""
    from ..engine import Keep, Plan, RunInputs, executor_for, fly, preflight, scenario_result
    from ..executors import DEFAULT_TIME_LIMIT_S
    from ..monitors.requirements import load_requirements
    from ..options import Where

    wall0 = time.perf_counter()
    path = Path(scenarios_path) if scenarios_path else default_paper_scenarios_path()
    scenarios = load_scenario_set(path)
    check_paper_set(scenarios, str(path))
    sources = as_sources(BUILTIN)
    requirements = load_requirements(sources)
    preflight(scenarios, requirements, Path(fmu_path), Path(map_path) if map_path else None)
    if claim is not None:
        claim([f"traces/{s.id}.parquet" for s in scenarios])
    inputs = RunInputs.of(Path(fmu_path), Path(map_path) if map_path else None, sources)
    plan = Plan.of(scenarios, inputs, Keep(trace=True, folder=str(out_dir)))
    with executor_for(Where(), len(scenarios), DEFAULT_TIME_LIMIT_S, plots=False) as executor:  # figures: here
        landings = {x.index: x for x in fly(plan, executor)}
    by_id = {s.id: scenario_result(landings[i].record, s.data, landings[i].trace) for i, s in enumerate(scenarios)}
    return PaperRuns(by_id, requirements, time.perf_counter() - wall0)
