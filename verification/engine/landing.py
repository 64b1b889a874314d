"""The one task type and the one outcome type of the code base: :class:`LandingTask` in, :class:`Landing` out.

A landing's ``record`` is the JSON-ready dict a campaign's ``results.jsonl`` stores, one per landing::

    {"index", "id", "error", "metrics", "events", "verdicts", "parameters_flown"}   # flown
    {"index", "id", "error", "metrics": null, "events": null, "verdicts": [], ["retry": true]}   # errored

An errored landing (an invalid draw, a crash, a time limit, a controller that raised or exited) is a
:class:`Landing` with ``record["error"]`` set; ``retry`` marks one whose worker was killed from outside (``campaign
--resume`` runs it again). :func:`scenario_result` is the one conversion into the reports' ``ScenarioResult``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..cosim.scenario import Scenario
from ..cosim.trace import Trace
from ..jsondata import plain
from ..monitors.results import ScenarioResult
from ..monitors.verdict import Verdict
from .inputs import RunInputs
from .plan import Keep

__all__ = ["TIMING_FIELDS", "Landing", "LandingTask", "errored_record", "flown_record", "scenario_result"]

TIMING_FIELDS = ("wall_s",)
"""Metrics that measure the machine, not the landing (left out when runs or re-simulations are compared)."""


@dataclass(frozen=True)
class LandingTask:
    """Everything a worker needs to fly landing ``index``: the validated scenario (never validated again), what to
    keep, and the run's inputs (picklable)."""

    index: int
    scenario: Scenario
    keep: Keep
    inputs: RunInputs


@dataclass
class Landing:
    """One landing's outcome: its record, and its trace when the plan keeps traces (None otherwise, and when it
    errored); ``timings_s`` the worker's seconds per stage (``simulation``, ``monitors``, ``traces``, ...)."""

    index: int
    scenario_id: str
    record: dict[str, Any]
    trace: Trace | None = None
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def error(self) -> str | None:
        return self.record["error"]

    @property
    def failed_severities(self) -> list[str]:
        """The severities of the requirements that failed on this landing (for the progress line)."""
        return [v["severity"] for v in self.record["verdicts"] if not v["passed"]]


def errored_record(index: int, scenario_id: str, error: str, *, retry: bool = False) -> dict[str, Any]:
    """The record of a landing that did not complete; ``retry``: its worker was killed from outside."""
    record = {"index": index, "id": scenario_id, "error": error, "metrics": None, "events": None, "verdicts": []}
    return record | {"retry": True} if retry else record


def flown_record(index: int, trace: Trace, verdicts: Sequence[Verdict], error: str | None) -> dict[str, Any]:
    """The record of a flown landing: metrics, events, verdicts and the plant parameter values it flew."""
    return {
        "index": index,
        "id": trace.info.scenario_id,
        "error": error,
        "metrics": plain(trace.metrics),
        "events": plain(trace.events),
        "verdicts": [plain(v.to_dict()) for v in verdicts],
        "parameters_flown": plain(trace.scenario.get("plant_parameters_flown")),
    }


def scenario_result(record: Mapping[str, Any], data: Mapping[str, Any], trace: Trace | None = None,
                    flown: Mapping[str, Any] | None = None) -> ScenarioResult:  # fmt: skip
    """A landing's record as the reports' :class:`ScenarioResult`: with its ``trace`` when kept (the scenario data
    the trace carries), else a trace of no rows holding the record's metrics and events beside ``data`` (the
    scenario as plain data); ``flown``: the plant parameters flown as the reports show them (None: the record's)."""
    verdicts = [Verdict(**v) for v in record["verdicts"]]
    if trace is not None:
        scenario = trace.scenario if flown is None else {**trace.scenario, "plant_parameters_flown": flown}
        return ScenarioResult(record["id"], scenario, trace, verdicts, error=record["error"])
    data = dict(data)
    flown = record.get("parameters_flown") if flown is None else flown
    if flown is not None:  # (records of an older slopeland have none)
        data["plant_parameters_flown"] = flown
    stub = None
    if record["metrics"] is not None:
        stub = Trace({"t": np.empty(0)}, dict(record["events"] or {}), dict(record["metrics"]), data)
    return ScenarioResult(record["id"], data, stub, verdicts, error=record["error"])
