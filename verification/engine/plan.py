"""What the engine flies: a :class:`Plan` of validated scenarios, one :class:`RunInputs` and what to :class:`Keep`."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sized
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slopeland.errors import SlopelandError

from ..cosim.scenario import Scenario, validate_scenario
from ..monitors.sources import default_requirements_path
from .inputs import RunInputs

__all__ = ["Invalid", "Item", "Keep", "Plan", "default_scenarios_path", "validated"]


def default_scenarios_path() -> Path:
    """The built-in scenario set (``requirements/scenarios/default.toml``)."""
    return default_requirements_path() / "scenarios" / "default.toml"


@dataclass(frozen=True)
class Keep:
    """What each landing of a plan keeps beside its record.

    ``trace``: the trace travels back to the parent (the reports draw from it). ``folder``: where the worker
    writes ``traces/<id>.parquet`` (and with ``recordings`` ``recordings/<id>.rrd``, and the scenario plot at
    ``plots[id]``, a path in the folder); None writes nothing. ``only``: the requirement IDs checked (empty: all).
    """

    trace: bool = False
    folder: str | None = None
    recordings: bool = False
    plots: Mapping[str, str] = field(default_factory=dict)
    only: tuple[str, ...] = ()


@dataclass(frozen=True)
class Invalid:
    """A scenario that does not validate (a campaign's invalid draw): its landing is errored with the reason."""

    scenario_id: str
    reason: str


Item = tuple[int, Scenario | Invalid]
"""One landing of a plan: its index and its validated scenario (or why it has none)."""


@dataclass
class Plan:
    """The landings a command flies: ``items`` in index order, validated once, in this process (a campaign
    streams them lazily, so validating its draws overlaps the flights), one set of run inputs and what to keep."""

    items: Iterable[Item]
    inputs: RunInputs
    keep: Keep = field(default_factory=Keep)
    size: int | None = None
    """How many items there are, when ``items`` is a stream (batches are sized by it); a list says itself."""

    def count(self) -> int | None:
        """How many landings the plan flies, if known."""
        return self.size if self.size is not None else len(self.items) if isinstance(self.items, Sized) else None

    @classmethod
    def of(cls, scenarios: Iterable[Scenario], inputs: RunInputs, keep: Keep | None = None) -> Plan:
        """A plan of validated scenarios, indexed in order."""
        return cls(list(enumerate(scenarios)), inputs, keep or Keep())


def validated(drafts: Iterable[tuple[int, Mapping[str, Any]]]) -> Iterator[Item]:
    """``(index, scenario data)`` drafts validated one at a time as the engine asks for them; one that does not
    validate becomes :class:`Invalid` (named ``scenario <index>``), never an exception."""
    for index, data in drafts:
        try:
            yield index, validate_scenario(data, f"scenario {index}")
        except SlopelandError as exc:
            yield index, Invalid(str(data.get("id", index)), str(exc))
