"""The campaign's worker function: fly one scenario, check its requirements, return metrics and verdicts only.

The task is plain data (scenario dict and paths), the result a JSON-ready dict (no trace), so it travels
cheaply between processes and machines and is streamed to disk as one line. The plant FMU is extracted and
instantiated once per worker process (``get_plant``) and reused for every scenario that process flies.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from slopeland.errors import SlopelandError
from slopeland.verification.campaign.bundle import FileBundle
from slopeland.verification.monitors.requirements import RequirementSources

__all__ = ["SweepTask", "errored_record", "sweep_one"]


@dataclass(frozen=True)
class SweepTask:
    """Everything a worker needs for scenario ``index`` (picklable).

    Without ``files`` the paths must exist on the worker; with them (remote clusters) the worker writes the
    bundled files once to a local cache and uses those instead of the paths.
    """

    index: int
    scenario: dict[str, Any]
    fmu_path: str
    map_path: str | None
    requirements: RequirementSources
    files: FileBundle | None = None

    def local_paths(self) -> tuple[str, str | None, RequirementSources]:
        """(FMU, mapping, requirement sources) on this worker."""
        if self.files is None:
            return self.fmu_path, self.map_path, self.requirements
        return self.files.materialize()


def errored_record(index: int, scenario_id: str, error: str, *, retry: bool = False) -> dict[str, Any]:
    """The record of a scenario that did not complete (invalid, FMU error, crash, time limit); ``retry`` marks
    one whose worker was killed from outside (``--resume`` runs it again)."""
    record = {"index": index, "id": scenario_id, "error": error, "metrics": None, "events": None, "verdicts": []}
    return record | {"retry": True} if retry else record


def sweep_one(task: SweepTask) -> dict[str, Any]:
    """Fly scenario ``task.index``; never raises for a bad landing or a bad scenario (the record says why)."""
    from slopeland.verification.cosim.scenario import validate_scenario
    from slopeland.verification.jsondata import plain
    from slopeland.verification.pipeline import fly_and_check, run_error

    sid = str(task.scenario.get("id", task.index))
    try:
        scenario = validate_scenario(task.scenario, f"scenario {task.index}")
        trace, verdicts = fly_and_check(scenario, *task.local_paths())
    except SlopelandError as exc:
        return errored_record(task.index, sid, str(exc))
    return {
        "index": task.index,
        "id": sid,
        "error": run_error(trace),
        "metrics": plain(trace.metrics),
        "events": plain(trace.events),
        "verdicts": [plain(v.to_dict()) for v in verdicts],
        "parameters_flown": plain(trace.scenario.get("plant_parameters_flown")),
    }
