"""Which landings fly together: the plan's tasks grouped into lockstep batches (parent), and a batch cut to what
the worker's address space holds (worker). docs/batching.md.
"""

from __future__ import annotations

import resource
from collections.abc import Iterable, Iterator

from ..cosim.lockstep import group_key
from .landing import LandingTask

__all__ = ["BYTES_PER_LANDING_STEP", "batched", "fitting"]

BYTES_PER_LANDING_STEP = 1200
"""What one landing-step of a batch holds at most, about: its sensor layer's up-front tables (draws, gains,
frames, delay history: some 25 floats per step the time limit allows) and its recorded row (plant outputs,
measurements, commands, controller signals: some 55 floats per step flown), with room for the copies made when
the traces are assembled."""


def batched(tasks: Iterable[LandingTask], k: int) -> Iterator[tuple[LandingTask, ...]]:
    """``tasks`` as executor items: tuples of up to ``k`` tasks of one group, in the order their groups fill up
    (the last, partial ones at the end); a task without a group (a controller with no batched form) alone."""
    open_groups: dict[tuple, list[LandingTask]] = {}
    for task in tasks:
        key = group_key(task.scenario) if k > 1 else None
        if key is None:
            yield (task,)
            continue
        group = open_groups.setdefault(key, [])
        group.append(task)
        if len(group) == k:
            yield tuple(open_groups.pop(key))
    for group in open_groups.values():
        yield tuple(group)


def fitting(tasks: tuple[LandingTask, ...]) -> list[tuple[LandingTask, ...]]:
    """``tasks`` cut into batches whose memory (:data:`BYTES_PER_LANDING_STEP` per step each landing's time limit
    allows) fits in half of what this process's address-space limit (``RLIMIT_AS``) leaves; all of them as
    one batch when there is no limit."""
    limit, _ = resource.getrlimit(resource.RLIMIT_AS)
    if limit == resource.RLIM_INFINITY:
        return [tasks]
    budget = (limit - _address_space_bytes()) // 2
    out: list[tuple[LandingTask, ...]] = []
    current: list[LandingTask] = []
    used = 0
    for task in tasks:
        need = (task.scenario.n_steps + 1) * BYTES_PER_LANDING_STEP
        if current and used + need > budget:
            out.append(tuple(current))
            current, used = [], 0
        current.append(task)
        used += need
    return [*out, tuple(current)] if current else out


def _address_space_bytes() -> int:
    """This process's virtual memory size (``VmSize``), 0 where /proc does not say."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0
