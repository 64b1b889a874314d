"""The executor interface: items in, :class:`Outcome` objects out, in completion order."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

__all__ = ["DEFAULT_TIME_LIMIT_S", "Executor", "Item", "Outcome", "time_units"]

DEFAULT_TIME_LIMIT_S = 300.0
"""Wall-clock limit per scenario of ``run``, ``verify`` and ``paper`` [s] (``--timeout`` changes it)."""

Item = tuple[int, Any]
"""An item to run: its index and the (picklable) argument of the function."""


def time_units(argument: Any) -> int:
    """How many of an executor's per-item time limits an item's argument gets: one per landing of a batch (a
    tuple of landings flown together), else one."""
    return max(1, len(argument)) if isinstance(argument, tuple) else 1


@dataclass(frozen=True)
class Outcome:
    """The result of one item: ``value`` when the function returned, else ``error`` (a one-line reason)."""

    index: int
    value: Any = None
    error: str | None = None
    retry: bool = False
    """The worker was killed from outside (not the item's fault): worth running again."""


class Executor:
    """Run ``fn(item)`` for each item; :meth:`run` yields an :class:`Outcome` per item as it finishes."""

    name = "executor"
    crash_safe = True
    workers = 1
    batch: int | None = None
    """Landings of one group its items may hold (``--batch``; None: the engine's choice, 1: one per item)."""

    def run(self, fn: Callable[[Any], Any], items: Iterable[Item]) -> Iterator[Outcome]:
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers (idempotent)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
