"""The noise re-check of a falsifying case: the same input flown with other sensor seeds, and its label.

A counterexample is one: every reproduced falsification exits 1. The re-check says how much it depends on its
sensor noise draw. Over :data:`NOISE_RECHECK_SEEDS` other seeds, the failures k of the n landings that did not
error give a Wilson 95 % interval of the failure rate; the case is ``robust`` when its lower bound is above 0.5
(it fails for most draws of the noise), else ``seed-specific`` (``--robust-only`` exits 0 on these alone). A
scenario none of whose channels draws from the seed (:func:`~..cosim.sensors.uses_seed`) flies the same landing
with every seed: no re-check flights, and the case is ``robust``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..campaign.wilson import wilson_interval
from ..cosim.sensors import uses_seed
from ..engine import Plan, fly, validated
from ..executors import Executor
from ..monitors.requirements import Requirement
from .objective import Target

if TYPE_CHECKING:
    from .prepare import Falsification

__all__ = ["NOISE_RECHECK_SEEDS", "ROBUST", "SEED_SPECIFIC", "noise_label", "noise_recheck", "noise_seeds"]

NOISE_RECHECK_SEEDS = 20
ROBUST, SEED_SPECIFIC = "robust", "seed-specific"


def noise_seeds(noise_seed: int, count: int = NOISE_RECHECK_SEEDS) -> list[int]:
    """``count`` sensor seeds other than ``noise_seed`` for the post-search re-check (from its SeedSequence)."""
    state = np.random.SeedSequence([noise_seed, 0x5EED]).generate_state(count + 1, dtype=np.uint32)
    return [int(s) for s in state if int(s) != noise_seed][:count]


def noise_label(failing: int, flown: int) -> tuple[str, tuple[float, float]]:
    """(label, Wilson 95 % interval of the failure rate) of ``failing`` of ``flown`` re-check landings."""
    interval = wilson_interval(failing, flown)
    return (ROBUST if interval[0] > 0.5 else SEED_SPECIFIC), interval


def noise_recheck(data: Mapping[str, Any], requirement: Requirement, plan: Falsification,
                  executor: Executor) -> dict[str, Any]:  # fmt: skip
    """The falsifying input flown with other sensor seeds (none when no channel draws from the seed): how many
    still fail (errored counted apart), the interval of that rate and the label."""
    dropouts = ((data.get("inputs") or {}).get("dropout_prob") or {}).get("values", ())
    if not uses_seed(data.get("sensors") or {}) and not any(dropouts):  # (a dropout signal draws too)
        return {"seeds": [], "still_failing": None, "errored": 0, "margins": [], "failure_rate_ci95": None,
                "label": ROBUST, "why": "noise-free: every sensor seed flies the same landing"}  # fmt: skip
    seeds = noise_seeds(plan.noise_seed)
    single = Target.single(requirement)
    scenarios = ((i, {**data, "seed": seed, "id": f"{data['id']}-noise{i}"}) for i, seed in enumerate(seeds))
    records = {x.index: x.record for x in fly(Plan(validated(scenarios), plan.inputs), executor)}
    ordered = [records[i] for i in range(len(seeds))]
    failing = sum(single.falsified(r) for r in ordered)
    errored = sum(r["error"] is not None for r in ordered)
    label, interval = noise_label(failing, len(seeds) - errored)
    return {
        "seeds": seeds,
        "still_failing": failing,
        "errored": errored,
        "margins": [None if r["error"] else single.verdicts(r)[0]["margin"] for r in ordered],
        "failure_rate_ci95": list(interval),
        "label": label,
        "why": f"fails with {failing} of {len(seeds) - errored} other sensor seeds",
    }
