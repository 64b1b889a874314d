"""The searches of a falsification: :func:`run_searches` runs every target's, over the enumerated points, and
with ``slopeland falsify --runs N`` the same falsification is searched N times, with the optimiser seeds S,
S + 1, ..., S + N - 1, for the statistics ARCH-COMP's falsification track reports over them
(docs/falsification.md).

Run 0 is the falsification itself: its searches give every output a single run gives (falsifying cases, closest
approaches, convergence), with seed S. Runs 1 .. N - 1 are searched after it with the same budget and stop rule,
each search named ``<target>.s<seed>`` in the store, so ``--resume`` continues them and a larger ``--runs`` adds
runs to a finished store. Per requirement, ``falsify.json``'s entry gets ``runs``: the falsification rate with its
Wilson 95 % interval, each run's simulations to falsify (None: not within the budget), and their median and mean
over the runs that falsified (ARCH-COMP's FR, median and mean; None when none did).
"""

from __future__ import annotations

import dataclasses
import statistics
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from ..campaign.wilson import wilson_interval
from .search import Search

if TYPE_CHECKING:
    from .prepare import Falsification
    from .search import SearchContext

__all__ = ["point_budgets", "run_searches", "run_statistics", "runs_text", "search_other_runs"]


def point_budgets(budget: int, points: int) -> list[int]:
    """The budget split evenly over the enumerated points (the first ones get the remainder)."""
    return [budget // points + (1 if e < budget % points else 0) for e in range(points)]


def run_searches(plan: Falsification, ctx: SearchContext, out: dict[str, list[Search]] | None = None,
                 suffix: str = "") -> dict[str, list[Search]]:  # fmt: skip
    """Every search of the plan, in order: per target, the enumerated points one after another (``suffix``
    ends each search's name: another run's, :mod:`.runs`).

    With ``--stop first`` a target's remaining points are skipped once one of its searches falsified. Searches are
    added to ``out`` as they start, so an interrupted run still holds what was done.
    """
    points = len(plan.space.points)
    out = {} if out is None else out
    for target in plan.targets:
        out[target.name] = searches = []
        for e, budget in enumerate(point_budgets(plan.budget, points)):
            name = (target.name if points == 1 else f"{target.name}.p{e}") + suffix
            search = Search(ctx, target, e, budget, name)
            searches.append(search)
            if search.run().first_falsifying is not None and ctx.stop_first:
                break
    return out


def search_other_runs(plan: Falsification, ctx: SearchContext, out: list[dict[str, list[Search]]]) -> None:
    """Runs 1 .. N - 1 of the plan, one after another, each appended to ``out`` as it starts (an interrupted run
    still holds what was done)."""
    for seed in range(plan.seed + 1, plan.seed + plan.runs):
        out.append(searches := {})
        run_searches(plan, dataclasses.replace(ctx, seed=seed), searches, suffix=f".s{seed}")


def run_statistics(counts: Sequence[int | None], first_seed: int) -> dict[str, Any]:
    """A requirement's statistics over its runs' simulations to falsify (``counts``, run 0 first, None: not
    within the budget; seeds from ``first_seed``)."""
    counts = list(counts)
    falsified = [n for n in counts if n is not None]
    low, high = wilson_interval(len(falsified), len(counts))
    return {
        "runs": len(counts),
        "seeds": list(range(first_seed, first_seed + len(counts))),
        "falsified": len(falsified),
        "falsification_rate": len(falsified) / len(counts) if counts else None,
        "wilson95": [low, high],
        "simulations_to_falsify": counts,
        "median_simulations_to_falsify": statistics.median(falsified) if falsified else None,
        "mean_simulations_to_falsify": statistics.fmean(falsified) if falsified else None,
    }


def runs_text(entries: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The terminal's table of the runs' statistics (no lines for a single run)."""
    rows = {rid: e["runs"] for rid, e in entries.items() if e.get("runs")}
    if not rows:
        return []
    seeds = next(iter(rows.values()))["seeds"]
    lines = [f"\n{len(seeds)} runs, seeds {seeds[0]}-{seeds[-1]} (the table above is the first run's); simulations "
             f"to falsify over the runs that falsified:",
             f"{'requirement':<14} {'runs':>5} {'falsified':>10}  {'rate (Wilson 95 %)':<24} {'median':>8} "
             f"{'mean':>8}"]  # fmt: skip
    for rid, r in rows.items():
        low, high = r["wilson95"]
        rate = f"{100 * r['falsification_rate']:.0f} % [{100 * low:.0f}, {100 * high:.0f}] %"
        median = "-" if r["median_simulations_to_falsify"] is None else f"{r['median_simulations_to_falsify']:g}"
        mean = "-" if r["mean_simulations_to_falsify"] is None else f"{r['mean_simulations_to_falsify']:.1f}"
        lines.append(f"{rid:<14} {r['runs']:>5} {r['falsified']:>10}  {rate:<24} {median:>8} {mean:>8}")
    return lines
