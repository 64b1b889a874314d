"""The scalar a search minimises, from one landing record (the sweep worker's JSON-ready record).

Per requirement the objective is its signed margin (negative: violated). It keeps the order of the shared
worst-first rule (:func:`~slopeland.verification.monitors.ranking.worst_first_key`, the campaign report's
worst-case order), mapped to one float:

- a finite margin is the objective, saturated below at :data:`FLOOR` (``-1e6`` in the requirement's unit);
- a failure without a margin (not evaluable: no touchdown, envelope exit, non-finite value) scores
  ``FLOOR - 1 / (1 + end_s)`` with ``end_s`` the time the run ended, so it lies below every finite margin and an
  earlier end scores lower (worse); an unknown end scores ``FLOOR - 2``, the lowest value;
- ``--combined``: ``min_i(objective_i(margin_i / scale_i))`` over the selected requirements, with ``scale`` the
  requirement's ``scale`` field, by default the |threshold| of a metric check (a formula or a duration check,
  whose margin is a robustness in its condition's unit, needs ``scale``);
- an errored landing (FMI error, worker crash, time limit) has no trusted verdicts: it scores the worst (largest)
  objective of the candidates before it in ask order (:data:`ERRORED_FIRST` when there is none), so the
  optimiser moves away from it, and it never falsifies.

CMA-ES and DE only compare objectives, so the saturation and the not-evaluable band change no decision of theirs
as long as margins stay above ``FLOOR``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from slopeland.errors import ConfigError

from ..monitors.ranking import worst_first_key
from ..monitors.requirements import MetricCheck, Requirement

__all__ = ["ERRORED_FIRST", "FLOOR", "OBJECTIVE_VERSION", "Target", "errored_score", "scale_of", "score"]

OBJECTIVE_VERSION = "margin-floor/2"  # 2: duration-check margins graded in their condition's unit (MARGINS_VERSION 2)
"""Names the rule above; stored in the manifest, so a resumed search never mixes two rules."""
FLOOR = -1.0e6
"""Finite margins saturate here; not-evaluable failures score in ``[FLOOR - 2, FLOOR)``."""
ERRORED_FIRST = -FLOOR
"""The score of an errored landing with no completed landing before it."""


def score(margin: float | None, end_s: float | None) -> float:
    """One verdict's objective, ordered exactly as :func:`worst_first_key` orders (margin, end)."""
    rank, value, _ = worst_first_key(margin, end_s)
    if rank == 1:
        return max(value, FLOOR)
    if not math.isfinite(value):
        return FLOOR - 2.0
    return FLOOR - 1.0 / (1.0 + max(value, 0.0))


def errored_score(before: Iterable[float]) -> float:
    """An errored landing's objective: the worst (largest) objective before it, else :data:`ERRORED_FIRST`."""
    return max(before, default=ERRORED_FIRST)


def scale_of(requirement: Requirement) -> float:
    """The margin scale of ``--combined``: the ``scale`` field, else a metric check's |threshold|."""
    if requirement.scale is not None:
        return requirement.scale
    check = requirement.check
    if isinstance(check, MetricCheck) and check.threshold != 0.0:
        return abs(check.threshold)
    raise ConfigError(
        f"{requirement.source} [{requirement.id}]: --combined needs a margin scale: add scale = <typical margin "
        f"in {requirement.unit}> to the requirement"
    )


@dataclass(frozen=True)
class Target:
    """What one search minimises: a requirement's margin (``name`` = its ID) or the combined objective."""

    name: str
    ids: tuple[str, ...]
    scales: tuple[float, ...]

    @classmethod
    def single(cls, requirement: Requirement) -> Target:
        return cls(requirement.id, (requirement.id,), (1.0,))

    @classmethod
    def combined(cls, requirements: Sequence[Requirement]) -> Target:
        return cls("combined", tuple(r.id for r in requirements), tuple(scale_of(r) for r in requirements))

    def verdicts(self, record: Mapping[str, Any]) -> list[Mapping[str, Any]]:
        """The record's verdicts of this target's requirements, in target order."""
        by_id = {v["requirement_id"]: v for v in record["verdicts"]}
        return [by_id[rid] for rid in self.ids]

    def score(self, record: Mapping[str, Any]) -> float | None:
        """The objective of a completed landing; None for an errored one (see :func:`errored_score`)."""
        if record["error"] is not None:
            return None
        end_s = (record["events"] or {}).get("end")
        return min(
            score(None if v["margin"] is None else v["margin"] / scale, end_s)
            for v, scale in zip(self.verdicts(record), self.scales, strict=True)
        )

    def falsified(self, record: Mapping[str, Any], requirement_id: str | None = None) -> bool:
        """True when the landing completed and a selected requirement (or ``requirement_id``) failed."""
        if record["error"] is not None:
            return False
        ids = self.ids if requirement_id is None else (requirement_id,)
        return any(not v["passed"] for v in self.verdicts(record) if v["requirement_id"] in ids)
