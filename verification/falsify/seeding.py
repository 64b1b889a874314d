"""``slopeland falsify SPEC --seed-from CAMPAIGN_OUT``: each search starts from the worst landings of a campaign of
the same spec (docs/falsification.md).

The campaign's folder must hold a campaign of SPEC itself (``campaign.json``'s spec identity equal to SPEC's),
so that each record's index gives its raw draws (:meth:`~..campaign.spec.CampaignSpec.raw_values`), which map
back onto the search's unit box (continuous: ``(raw - low) / (high - low)``, clipped into the box as a
``normal`` draw beyond the searched interval is; integer: the middle of its value's cell) and onto its enumerated
point. Per target and point, the :data:`SEEDED` completed landings with the lowest objective (the target's own,
from the records' verdicts; landings whose records lack a target requirement's verdict are not used) are the
search's first generation: flown again with the search's noise seed (under sensor noise the campaign's own seed
gave another landing) and counted as simulations, then the optimiser goes on from them (``portfolio`` and
``nelder-mead``: in the history the first local run starts from; ``cma``: its first ``x0`` is the best of them).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.errors import ConfigError

from ..campaign.spec import CampaignSpec
from ..validation import read_json
from .objective import Target
from .space import Dimension, SearchSpace

__all__ = ["SEEDED", "campaign_starts", "unit"]

SEEDED = 8
"""Campaign landings that start each search (per target and enumerated point)."""


def unit(dimension: Dimension, raw: Any) -> float:
    """The unit-box coordinate of ``raw`` on ``dimension`` (the inverse of :meth:`Dimension.raw`)."""
    if dimension.values:
        return (dimension.values.index(raw) + 0.5) / len(dimension.values)
    return min(max((float(raw) - dimension.low) / (dimension.high - dimension.low), 0.0), 1.0)


def campaign_starts(folder: Path, spec: CampaignSpec, space: SearchSpace,
                    targets: Sequence[Target]) -> dict[tuple[str, int], np.ndarray]:  # fmt: skip
    """(target name, point index) -> the unit-box coordinates of its starting landings (rows, best first)."""
    from ..campaign.store import read_records

    manifest = read_json(folder / "campaign.json", kind="campaign manifest")
    if not isinstance(manifest, Mapping):
        raise ConfigError(f"--seed-from {folder}: campaign.json is not a campaign manifest (a JSON object)")
    if manifest.get("spec_identity") != spec.identity():
        raise ConfigError(f"--seed-from {folder}: a campaign of another spec ({manifest.get('spec_path')!r}, "
                          f"identity {manifest.get('spec_identity')!r}), not of {spec.source}")  # fmt: skip
    records = read_records(folder / "results.jsonl")
    if not records:
        raise ConfigError(f"--seed-from {folder}: results.jsonl holds no landing")
    points = [tuple(p.items()) for p in space.points]
    point_of = {int(k): points.index(tuple((field, spec.raw_values(int(k))[field]) for field, _ in space.enumerated))
                for k in records}  # (each landing's enumerated point, found once for every target)  # fmt: skip
    out: dict[tuple[str, int], np.ndarray] = {}
    for target in targets:
        ranked: dict[int, list[tuple[float, int]]] = {}
        for index, record in records.items():
            objective = _objective(target, record)
            if objective is not None:
                ranked.setdefault(point_of[int(index)], []).append((objective, int(index)))
        for point, scored in ranked.items():
            best = sorted(scored)[:SEEDED]
            out[target.name, point] = np.array([[unit(dim, spec.raw_values(k)[dim.field]) for dim in space.dimensions]
                                                for _, k in best])  # fmt: skip
    return out


def _objective(target: Target, record: Mapping[str, Any]) -> float | None:
    """The target's objective of a campaign record (None: errored, or a target requirement not checked there)."""
    checked = {v["requirement_id"] for v in record.get("verdicts") or ()}
    if record.get("error") is not None or not set(target.ids) <= checked:
        return None
    return target.score(record)
