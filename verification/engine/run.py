"""The parent side of the engine: the executor a command asked for, and a plan flown on it (the only place in
slopeland, beside the one supervision helper, that hands work to the executors)."""

from __future__ import annotations

import contextlib
import functools
import sys
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path

from ..executors import Executor, Outcome, SerialExecutor, make_executor, supervise_one
from ..options import Where
from .batches import batched
from .figures import Figure, draw_figure
from .fly import fly_batch, fly_one
from .landing import Landing, LandingTask, errored_record
from .plan import Invalid, Plan

__all__ = [
    "BATCH",
    "MAX_BATCH",
    "MAX_JOBS_PER_CORE",
    "REFILL",
    "draw",
    "executor_for",
    "fly",
    "fly_alone",
    "item_size",
    "job_count",
]

BATCH = 64
"""Landings of one group a batch flies in lockstep by default, for plans large enough (``--batch`` sets it)."""
REFILL = 4
"""A batch of K slots is one executor item of up to this many times K landings: a landing that ends gives its
slot to the next, so the batch stays full (docs/batching.md); as long as every worker still gets two items."""
MAX_BATCH = 1024
"""Most landings of one batch (``--batch`` beyond it is capped, with a note)."""
SHARED_BATCH_MIN = 16
"""A plan too small to give each worker ``--batch`` landings flies in batches of each worker's share when that
share is at least this many, else one landing at a time: below about 16 slots a landing-step in lockstep costs
more than alone (``bench_campaign.py``: 39.2 against 41.0 us at K = 16, docs/batching.md), and one batch of a
whole falsification generation left the other workers idle."""
MAX_JOBS_PER_CORE = 4
"""Most worker processes per core (``--jobs``, ``--dask-local``; ``SLOPELAND_MAX_JOBS`` sets the maximum)."""


def job_count(jobs: int | None, items: int | None = None, flag: str = "--jobs") -> int:
    """Worker processes for ``items`` landings: ``jobs`` (None or 0: one per core), at most ``items`` and at most
    the maximum (:data:`MAX_JOBS_PER_CORE` per core, or ``SLOPELAND_MAX_JOBS``; capping past it says so)."""
    import os

    from ..validation import env_limit

    cores = os.cpu_count() or 1
    limit = env_limit("SLOPELAND_MAX_JOBS", MAX_JOBS_PER_CORE * cores)
    wanted = jobs if jobs else cores
    if wanted > limit:
        print(f"note: {flag} {wanted} capped at {limit} worker processes ({MAX_JOBS_PER_CORE} per core; "
              "SLOPELAND_MAX_JOBS sets the maximum)", file=sys.stderr)  # fmt: skip
        wanted = limit
    return max(1, min(wanted, items) if items is not None else wanted)


def executor_for(where: Where, landings: int | None, timeout_s: float | None, *, plots: bool = True) -> Executor:
    """The executor ``where`` names for ``landings`` landings (workers capped at the landings, None: not, and at
    the maximum, :func:`job_count`), each landing limited to ``timeout_s``; close it when done (a ``with``
    block). ``plots``: its workers will draw."""
    dask_local = job_count(where.dask_local, landings, "--dask-local") if where.dask_local else None
    executor = make_executor(jobs=job_count(where.jobs, landings), scheduler=where.scheduler, dask_local=dask_local,
                             serial=where.serial, timeout_s=timeout_s, plots=plots)  # fmt: skip
    executor.batch = where.batch
    if where.batch is not None and where.batch > MAX_BATCH:
        print(f"note: --batch {where.batch} capped at {MAX_BATCH} landings per batch (a batch's tables grow with "
              "it, and it flies on one worker)", file=sys.stderr)  # fmt: skip
        executor.batch = MAX_BATCH
    return executor


def _landing(outcome: Outcome, ids: dict[int, str]) -> Landing:
    """The landing of an executor's outcome: its value, or an errored landing with the reason."""
    sid = ids.pop(outcome.index)
    if outcome.error is None:
        return outcome.value
    return Landing(outcome.index, sid, errored_record(outcome.index, sid, outcome.error, retry=outcome.retry))


def landings(plan: Plan, executor: Executor) -> Iterator[Landing]:
    """The plan's landings on ``executor`` in completion order; an invalid item is an errored landing at once.

    Landings of one group (:func:`~slopeland.verification.cosim.lockstep.group_key`) fly in batches of
    ``executor.batch`` (default :data:`BATCH`) slots in lockstep, refilled from an executor item of up to
    :data:`REFILL` times as many landings with the time limit of all its landings; a batch whose worker crashed,
    hung or exited is flown again one landing at a time, so the faulty landing alone is errored."""
    ids: dict[int, str] = {}
    invalid: deque[Landing] = deque()
    batches: dict[int, tuple[LandingTask, ...]] = {}
    again: list[LandingTask] = []

    def tasks() -> Iterator[LandingTask]:
        for index, item in plan.items:
            if isinstance(item, Invalid):
                invalid.append(Landing(index, item.scenario_id, errored_record(index, item.scenario_id, item.reason)))
                continue
            ids[index] = item.id
            yield LandingTask(index, item, plan.keep, plan.inputs)

    def units(source: Iterable[LandingTask], k: int) -> Iterator[tuple[int, tuple[LandingTask, ...]]]:
        for unit in batched(source, k):
            batches[unit[0].index] = unit
            yield unit[0].index, unit

    slots = _batch_size(executor, plan.count())
    size = item_size(slots, executor, plan.count())
    for outcome in executor.run(functools.partial(fly_batch, slots=slots), units(tasks(), size)):
        while invalid:
            yield invalid.popleft()
        unit = batches.pop(outcome.index)
        if outcome.error is not None and len(unit) > 1:
            again += unit  # who of the batch failed: each flies again alone
            continue
        yield from _landings(outcome, unit, ids)
    yield from invalid
    if again:
        for outcome in executor.run(fly_batch, units(again, 1)):
            yield from _landings(outcome, batches.pop(outcome.index), ids)


def _batch_size(executor: Executor, landings: int | None) -> int:
    """``--batch`` when given, but no more than each worker's share of the plan (one batch of a small plan would
    leave the other workers idle), and one at a time when that share is below :data:`SHARED_BATCH_MIN`; without
    ``--batch``, :data:`BATCH` landings for a plan large enough to give every worker at least two full batches,
    and one at a time for smaller plans (a verify set, a campaign's re-simulated cases, a falsification
    generation): a batch pays off only over many landings (docs/batching.md)."""
    if executor.batch:
        share = executor.batch if landings is None else -(-landings // executor.workers)
        if share >= executor.batch:
            return executor.batch
        return share if share >= SHARED_BATCH_MIN else 1
    return BATCH if landings is not None and landings >= 2 * executor.workers * BATCH else 1


def item_size(slots: int, executor: Executor, landings: int | None) -> int:
    """Landings per executor item for batches of ``slots`` in lockstep: up to :data:`REFILL` times as many,
    while every worker still gets two items."""
    if slots == 1 or landings is None:
        return slots
    return max(slots, min(REFILL * slots, landings // (2 * executor.workers)))


def _landings(outcome: Outcome, unit: tuple[LandingTask, ...], ids: dict[int, str]) -> list[Landing]:
    """The landings of an executor's outcome for ``unit``: its values, or each landing errored with the reason."""
    for task in unit:
        ids.pop(task.index)
    if outcome.error is None:
        return outcome.value
    return [Landing(t.index, t.scenario.id, errored_record(t.index, t.scenario.id, outcome.error, retry=outcome.retry))
            for t in unit]  # fmt: skip


def fly(plan: Plan, executor: Executor, on_landing: Callable[[Landing], None] | None = None) -> list[Landing]:
    """Fly the plan on ``executor``: every landing in completion order, ``on_landing`` called with each as it
    arrives (an interrupt propagates; what ``on_landing`` saw is what finished)."""
    out = []
    for landing in landings(plan, executor):
        out.append(landing)
        if on_landing is not None:
            on_landing(landing)
    return out


def draw(figures: Sequence[Figure], executor: Executor | None = None,
         on_drawn: Callable[[Figure, str | None], None] | None = None) -> dict[str, Path]:  # fmt: skip
    """Draw ``figures`` on ``executor``'s workers in parallel (None: in this process), the dearest first; the path
    of each drawn by its name, ``on_drawn(figure, error)`` called as each ends. A figure that fails is left out
    with one warning line (what it would illustrate is written without it); a full disk stops the run."""
    order = sorted(range(len(figures)), key=lambda i: -figures[i].cost)
    drawn: dict[str, Path] = {}
    with contextlib.ExitStack() as stack:
        runner = executor or stack.enter_context(SerialExecutor(scratch=False))
        for outcome in runner.run(draw_figure, [(i, figures[i]) for i in order]):
            figure = figures[outcome.index]
            if outcome.error is None:
                drawn[figure.name] = outcome.value[0]
            else:
                print(f"warning: {figure.name} not drawn: {outcome.error}", file=sys.stderr)
            if on_drawn is not None:
                on_drawn(figure, outcome.error)
    return drawn


def fly_alone(plan: Plan, timeout_s: float) -> Landing:
    """The plan's one landing flown in a supervised child (:func:`~slopeland.verification.executors.supervise_one`,
    a forked copy of this process): a crash, an exit or a hang past ``timeout_s`` is its errored landing."""
    ((index, scenario),) = plan.items
    if isinstance(scenario, Invalid):
        return Landing(index, scenario.scenario_id, errored_record(index, scenario.scenario_id, scenario.reason))
    return _landing(supervise_one(fly_one, LandingTask(index, scenario, plan.keep, plan.inputs), timeout_s),
                    {index: scenario.id})  # fmt: skip
